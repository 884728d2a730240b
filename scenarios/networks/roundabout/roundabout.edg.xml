<?xml version="1.0" encoding="UTF-8"?>
<!-- Ring edges run counter-clockwise (right-hand traffic) and have priority over the arms. -->
<edges>
    <edge id="ring_EN" from="rE" to="rN" numLanes="2" speed="8.33" priority="5" shape="25.00,0.00 24.15,6.47 21.65,12.50 17.68,17.68 12.50,21.65 6.47,24.15 0.00,25.00"/>
    <edge id="ring_NW" from="rN" to="rW" numLanes="2" speed="8.33" priority="5" shape="0.00,25.00 -6.47,24.15 -12.50,21.65 -17.68,17.68 -21.65,12.50 -24.15,6.47 -25.00,0.00"/>
    <edge id="ring_WS" from="rW" to="rS" numLanes="2" speed="8.33" priority="5" shape="-25.00,0.00 -24.15,-6.47 -21.65,-12.50 -17.68,-17.68 -12.50,-21.65 -6.47,-24.15 -0.00,-25.00"/>
    <edge id="ring_SE" from="rS" to="rE" numLanes="2" speed="8.33" priority="5" shape="-0.00,-25.00 6.47,-24.15 12.50,-21.65 17.68,-17.68 21.65,-12.50 24.15,-6.47 25.00,-0.00"/>
    <edge id="E_in" from="oE" to="rE" numLanes="2" speed="13.89" priority="2"/>
    <edge id="E_out" from="rE" to="oE" numLanes="2" speed="13.89" priority="2"/>
    <edge id="N_in" from="oN" to="rN" numLanes="2" speed="13.89" priority="2"/>
    <edge id="N_out" from="rN" to="oN" numLanes="2" speed="13.89" priority="2"/>
    <edge id="W_in" from="oW" to="rW" numLanes="2" speed="13.89" priority="2"/>
    <edge id="W_out" from="rW" to="oW" numLanes="2" speed="13.89" priority="2"/>
    <edge id="S_in" from="oS" to="rS" numLanes="2" speed="13.89" priority="2"/>
    <edge id="S_out" from="rS" to="oS" numLanes="2" speed="13.89" priority="2"/>
</edges>
