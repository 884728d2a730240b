<?xml version="1.0" encoding="UTF-8"?>
<edges>
    <edge id="hw_in" from="W" to="M1" numLanes="3" speed="33.33" priority="3"/>
    <edge id="ramp" from="R" to="M1" numLanes="1" speed="22.22" priority="1"/>
    <edge id="hw_acc" from="M1" to="M2" numLanes="4" speed="33.33" priority="3"/>
    <edge id="hw_out" from="M2" to="E" numLanes="3" speed="33.33" priority="3"/>
</edges>
