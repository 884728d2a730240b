<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T08:38:36.190677+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="roundabout.nod.xml"/>
        <edge-files value="roundabout.edg.xml"/>
    </input>

    <output>
        <output-file value="roundabout.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
        <roundabouts.guess value="true"/>
    </processing>

    <building_defaults>
        <default.lanewidth value="3.5"/>
    </building_defaults>

    <junctions>
        <no-turnarounds value="true"/>
        <junctions.corner-detail value="5"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-200.00,-200.00,200.00,200.00" origBoundary="-200.00,-200.00,200.00,200.00" projParameter="!"/>

    <edge id=":rE_0" function="internal">
        <lane id=":rE_0_0" index="0" speed="7.46" length="8.47" width="3.50" shape="34.65,5.25 32.64,5.55 30.92,6.46 29.48,7.97 28.33,10.09"/>
        <lane id=":rE_0_1" index="1" speed="9.25" length="13.45" width="3.50" shape="34.65,1.75 31.54,2.24 28.85,3.71 26.59,6.17 24.75,9.60"/>
    </edge>
    <edge id=":rE_2" function="internal">
        <lane id=":rE_2_0" index="0" speed="7.46" length="8.47" width="3.50" shape="28.33,-10.09 29.48,-7.97 30.92,-6.46 32.64,-5.55 34.65,-5.25"/>
        <lane id=":rE_2_1" index="1" speed="8.36" length="10.84" width="3.50" shape="28.33,-10.09 30.02,-6.44 31.64,-3.83 33.18,-2.27 34.65,-1.75"/>
    </edge>
    <edge id=":rE_4" function="internal">
        <lane id=":rE_4_0" index="0" speed="8.33" length="20.20" width="3.50" shape="28.33,-10.09 29.90,-5.04 30.42,0.00 29.90,5.04 28.33,10.09"/>
        <lane id=":rE_4_1" index="1" speed="8.33" length="20.20" width="3.50" shape="24.75,-9.60 26.24,-4.80 26.74,-0.00 26.24,4.80 24.75,9.60"/>
    </edge>
    <edge id=":rN_0" function="internal">
        <lane id=":rN_0_0" index="0" speed="7.46" length="8.47" width="3.50" shape="-5.25,34.65 -5.55,32.64 -6.46,30.92 -7.97,29.48 -10.09,28.33"/>
        <lane id=":rN_0_1" index="1" speed="9.25" length="13.45" width="3.50" shape="-1.75,34.65 -2.24,31.54 -3.71,28.85 -6.17,26.59 -9.60,24.75"/>
    </edge>
    <edge id=":rN_2" function="internal">
        <lane id=":rN_2_0" index="0" speed="7.46" length="8.47" width="3.50" shape="10.09,28.33 7.97,29.48 6.46,30.92 5.55,32.64 5.25,34.65"/>
        <lane id=":rN_2_1" index="1" speed="8.36" length="10.84" width="3.50" shape="10.09,28.33 6.44,30.02 3.83,31.64 2.27,33.18 1.75,34.65"/>
    </edge>
    <edge id=":rN_4" function="internal">
        <lane id=":rN_4_0" index="0" speed="8.33" length="20.20" width="3.50" shape="10.09,28.33 5.04,29.90 -0.00,30.42 -5.04,29.90 -10.09,28.33"/>
        <lane id=":rN_4_1" index="1" speed="8.33" length="20.20" width="3.50" shape="9.60,24.75 4.80,26.24 0.00,26.74 -4.80,26.24 -9.60,24.75"/>
    </edge>
    <edge id=":rS_0" function="internal">
        <lane id=":rS_0_0" index="0" speed="7.46" length="8.47" width="3.50" shape="5.25,-34.65 5.55,-32.64 6.46,-30.92 7.97,-29.48 10.09,-28.33"/>
        <lane id=":rS_0_1" index="1" speed="9.25" length="13.45" width="3.50" shape="1.75,-34.65 2.24,-31.54 3.71,-28.85 6.17,-26.59 9.60,-24.75"/>
    </edge>
    <edge id=":rS_2" function="internal">
        <lane id=":rS_2_0" index="0" speed="7.46" length="8.47" width="3.50" shape="-10.09,-28.33 -7.97,-29.48 -6.46,-30.92 -5.55,-32.64 -5.25,-34.65"/>
        <lane id=":rS_2_1" index="1" speed="8.36" length="10.84" width="3.50" shape="-10.09,-28.33 -6.44,-30.02 -3.83,-31.64 -2.27,-33.18 -1.75,-34.65"/>
    </edge>
    <edge id=":rS_4" function="internal">
        <lane id=":rS_4_0" index="0" speed="8.33" length="20.20" width="3.50" shape="-10.09,-28.33 -5.04,-29.90 0.00,-30.42 5.04,-29.90 10.09,-28.33"/>
        <lane id=":rS_4_1" index="1" speed="8.33" length="20.20" width="3.50" shape="-9.60,-24.75 -4.80,-26.24 -0.00,-26.74 4.80,-26.24 9.60,-24.75"/>
    </edge>
    <edge id=":rW_0" function="internal">
        <lane id=":rW_0_0" index="0" speed="7.46" length="8.47" width="3.50" shape="-28.33,10.09 -29.48,7.97 -30.92,6.46 -32.64,5.55 -34.65,5.25"/>
        <lane id=":rW_0_1" index="1" speed="8.36" length="10.84" width="3.50" shape="-28.33,10.09 -30.02,6.44 -31.64,3.83 -33.18,2.27 -34.65,1.75"/>
    </edge>
    <edge id=":rW_2" function="internal">
        <lane id=":rW_2_0" index="0" speed="8.33" length="20.20" width="3.50" shape="-28.33,10.09 -29.90,5.04 -30.42,-0.00 -29.90,-5.04 -28.33,-10.09"/>
        <lane id=":rW_2_1" index="1" speed="8.33" length="20.20" width="3.50" shape="-24.75,9.60 -26.24,4.80 -26.74,0.00 -26.24,-4.80 -24.75,-9.60"/>
    </edge>
    <edge id=":rW_4" function="internal">
        <lane id=":rW_4_0" index="0" speed="7.46" length="8.47" width="3.50" shape="-34.65,-5.25 -32.64,-5.55 -30.92,-6.46 -29.48,-7.97 -28.33,-10.09"/>
        <lane id=":rW_4_1" index="1" speed="9.25" length="13.45" width="3.50" shape="-34.65,-1.75 -31.54,-2.24 -28.85,-3.71 -26.59,-6.17 -24.75,-9.60"/>
    </edge>

    <edge id="E_in" from="oE" to="rE" priority="2">
        <lane id="E_in_0" index="0" speed="13.89" length="165.35" width="3.50" shape="200.00,5.25 34.65,5.25"/>
        <lane id="E_in_1" index="1" speed="13.89" length="165.35" width="3.50" shape="200.00,1.75 34.65,1.75"/>
    </edge>
    <edge id="E_out" from="rE" to="oE" priority="2">
        <lane id="E_out_0" index="0" speed="13.89" length="165.35" width="3.50" shape="34.65,-5.25 200.00,-5.25"/>
        <lane id="E_out_1" index="1" speed="13.89" length="165.35" width="3.50" shape="34.65,-1.75 200.00,-1.75"/>
    </edge>
    <edge id="N_in" from="oN" to="rN" priority="2">
        <lane id="N_in_0" index="0" speed="13.89" length="165.35" width="3.50" shape="-5.25,200.00 -5.25,34.65"/>
        <lane id="N_in_1" index="1" speed="13.89" length="165.35" width="3.50" shape="-1.75,200.00 -1.75,34.65"/>
    </edge>
    <edge id="N_out" from="rN" to="oN" priority="2">
        <lane id="N_out_0" index="0" speed="13.89" length="165.35" width="3.50" shape="5.25,34.65 5.25,200.00"/>
        <lane id="N_out_1" index="1" speed="13.89" length="165.35" width="3.50" shape="1.75,34.65 1.75,200.00"/>
    </edge>
    <edge id="S_in" from="oS" to="rS" priority="2">
        <lane id="S_in_0" index="0" speed="13.89" length="165.35" width="3.50" shape="5.25,-200.00 5.25,-34.65"/>
        <lane id="S_in_1" index="1" speed="13.89" length="165.35" width="3.50" shape="1.75,-200.00 1.75,-34.65"/>
    </edge>
    <edge id="S_out" from="rS" to="oS" priority="2">
        <lane id="S_out_0" index="0" speed="13.89" length="165.35" width="3.50" shape="-5.25,-34.65 -5.25,-200.00"/>
        <lane id="S_out_1" index="1" speed="13.89" length="165.35" width="3.50" shape="-1.75,-34.65 -1.75,-200.00"/>
    </edge>
    <edge id="W_in" from="oW" to="rW" priority="2">
        <lane id="W_in_0" index="0" speed="13.89" length="165.35" width="3.50" shape="-200.00,-5.25 -34.65,-5.25"/>
        <lane id="W_in_1" index="1" speed="13.89" length="165.35" width="3.50" shape="-200.00,-1.75 -34.65,-1.75"/>
    </edge>
    <edge id="W_out" from="rW" to="oW" priority="2">
        <lane id="W_out_0" index="0" speed="13.89" length="165.35" width="3.50" shape="-34.65,5.25 -200.00,5.25"/>
        <lane id="W_out_1" index="1" speed="13.89" length="165.35" width="3.50" shape="-34.65,1.75 -200.00,1.75"/>
    </edge>
    <edge id="ring_EN" from="rE" to="rN" priority="5" shape="25.00,0.00 24.15,6.47 21.65,12.50 17.68,17.68 12.50,21.65 6.47,24.15 0.00,25.00">
        <lane id="ring_EN_0" index="0" speed="8.33" length="24.47" width="3.50" shape="28.33,10.09 26.24,15.15 21.42,21.42 15.15,26.24 10.09,28.33"/>
        <lane id="ring_EN_1" index="1" speed="8.33" length="24.47" width="3.50" shape="24.75,9.60 23.18,13.38 18.93,18.93 13.38,23.18 9.60,24.75"/>
    </edge>
    <edge id="ring_NW" from="rN" to="rW" priority="5" shape="0.00,25.00 -6.47,24.15 -12.50,21.65 -17.68,17.68 -21.65,12.50 -24.15,6.47 -25.00,0.00">
        <lane id="ring_NW_0" index="0" speed="8.33" length="24.47" width="3.50" shape="-10.09,28.33 -15.15,26.24 -21.42,21.42 -26.24,15.15 -28.33,10.09"/>
        <lane id="ring_NW_1" index="1" speed="8.33" length="24.47" width="3.50" shape="-9.60,24.75 -13.38,23.18 -18.93,18.93 -23.18,13.38 -24.75,9.60"/>
    </edge>
    <edge id="ring_SE" from="rS" to="rE" priority="5" shape="0.00,-25.00 6.47,-24.15 12.50,-21.65 17.68,-17.68 21.65,-12.50 24.15,-6.47 25.00,0.00">
        <lane id="ring_SE_0" index="0" speed="8.33" length="24.47" width="3.50" shape="10.09,-28.33 15.15,-26.24 21.42,-21.42 26.24,-15.15 28.33,-10.09"/>
        <lane id="ring_SE_1" index="1" speed="8.33" length="24.47" width="3.50" shape="9.60,-24.75 13.38,-23.18 18.93,-18.93 23.18,-13.38 24.75,-9.60"/>
    </edge>
    <edge id="ring_WS" from="rW" to="rS" priority="5" shape="-25.00,0.00 -24.15,-6.47 -21.65,-12.50 -17.68,-17.68 -12.50,-21.65 -6.47,-24.15 0.00,-25.00">
        <lane id="ring_WS_0" index="0" speed="8.33" length="24.47" width="3.50" shape="-28.33,-10.09 -26.24,-15.15 -21.42,-21.42 -15.15,-26.24 -10.09,-28.33"/>
        <lane id="ring_WS_1" index="1" speed="8.33" length="24.47" width="3.50" shape="-24.75,-9.60 -23.18,-13.38 -18.93,-18.93 -13.38,-23.18 -9.60,-24.75"/>
    </edge>

    <junction id="oE" type="dead_end" x="200.00" y="0.00" incLanes="E_out_0 E_out_1" intLanes="" shape="200.00,0.00 200.00,-7.00 200.00,0.00"/>
    <junction id="oN" type="dead_end" x="0.00" y="200.00" incLanes="N_out_0 N_out_1" intLanes="" shape="0.00,200.00 7.00,200.00 0.00,200.00"/>
    <junction id="oS" type="dead_end" x="0.00" y="-200.00" incLanes="S_out_0 S_out_1" intLanes="" shape="0.00,-200.00 -7.00,-200.00 0.00,-200.00"/>
    <junction id="oW" type="dead_end" x="-200.00" y="0.00" incLanes="W_out_0 W_out_1" intLanes="" shape="-200.00,0.00 -200.00,7.00 -200.00,0.00"/>
    <junction id="rE" type="priority" x="25.00" y="0.00" incLanes="E_in_0 E_in_1 ring_SE_0 ring_SE_1" intLanes=":rE_0_0 :rE_0_1 :rE_2_0 :rE_2_1 :rE_4_0 :rE_4_1" shape="34.65,7.00 34.65,-7.00 32.75,-7.37 31.95,-7.83 31.24,-8.48 30.64,-9.31 30.13,-10.33 22.95,-9.36 24.03,-6.24 24.68,-3.12 24.89,-0.00 24.68,3.12 24.03,6.24 22.95,9.36 30.13,10.33 31.24,8.48 31.95,7.83 32.75,7.37 33.65,7.09">
        <request index="0" response="010000" foes="010000" cont="0"/>
        <request index="1" response="110000" foes="110000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000011" cont="0"/>
        <request index="5" response="000000" foes="000010" cont="0"/>
    </junction>
    <junction id="rN" type="priority" x="0.00" y="25.00" incLanes="N_in_0 N_in_1 ring_EN_0 ring_EN_1" intLanes=":rN_0_0 :rN_0_1 :rN_2_0 :rN_2_1 :rN_4_0 :rN_4_1" shape="-7.00,34.65 7.00,34.65 7.37,32.75 7.83,31.95 8.48,31.24 9.31,30.64 10.33,30.13 9.36,22.95 6.24,24.03 3.12,24.68 0.00,24.89 -3.12,24.68 -6.24,24.03 -9.36,22.95 -10.33,30.13 -8.48,31.24 -7.83,31.95 -7.37,32.75 -7.09,33.65">
        <request index="0" response="010000" foes="010000" cont="0"/>
        <request index="1" response="110000" foes="110000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000011" cont="0"/>
        <request index="5" response="000000" foes="000010" cont="0"/>
    </junction>
    <junction id="rS" type="priority" x="0.00" y="-25.00" incLanes="S_in_0 S_in_1 ring_WS_0 ring_WS_1" intLanes=":rS_0_0 :rS_0_1 :rS_2_0 :rS_2_1 :rS_4_0 :rS_4_1" shape="9.36,-22.95 10.33,-30.13 8.48,-31.24 7.83,-31.95 7.37,-32.75 7.09,-33.65 7.00,-34.65 -7.00,-34.65 -7.37,-32.75 -7.83,-31.95 -8.48,-31.24 -9.31,-30.64 -10.33,-30.13 -9.36,-22.95 -6.24,-24.03 -3.12,-24.68 -0.00,-24.89 3.12,-24.68 6.24,-24.03">
        <request index="0" response="010000" foes="010000" cont="0"/>
        <request index="1" response="110000" foes="110000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000011" cont="0"/>
        <request index="5" response="000000" foes="000010" cont="0"/>
    </junction>
    <junction id="rW" type="priority" x="-25.00" y="0.00" incLanes="ring_NW_0 ring_NW_1 W_in_0 W_in_1" intLanes=":rW_0_0 :rW_0_1 :rW_2_0 :rW_2_1 :rW_4_0 :rW_4_1" shape="-30.13,10.33 -22.95,9.36 -24.03,6.24 -24.68,3.12 -24.89,0.00 -24.68,-3.12 -24.03,-6.24 -22.95,-9.36 -30.13,-10.33 -31.24,-8.48 -31.95,-7.83 -32.75,-7.37 -33.65,-7.09 -34.65,-7.00 -34.65,7.00 -32.75,7.37 -31.95,7.83 -31.24,8.48 -30.64,9.31">
        <request index="0" response="000000" foes="000000" cont="0"/>
        <request index="1" response="000000" foes="000000" cont="0"/>
        <request index="2" response="000000" foes="110000" cont="0"/>
        <request index="3" response="000000" foes="100000" cont="0"/>
        <request index="4" response="000100" foes="000100" cont="0"/>
        <request index="5" response="001100" foes="001100" cont="0"/>
    </junction>

    <connection from="E_in" to="ring_EN" fromLane="0" toLane="0" via=":rE_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="E_in" to="ring_EN" fromLane="1" toLane="1" via=":rE_0_1" dir="r" state="m" visibility="9.00"/>
    <connection from="N_in" to="ring_NW" fromLane="0" toLane="0" via=":rN_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="N_in" to="ring_NW" fromLane="1" toLane="1" via=":rN_0_1" dir="r" state="m" visibility="9.00"/>
    <connection from="S_in" to="ring_SE" fromLane="0" toLane="0" via=":rS_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="S_in" to="ring_SE" fromLane="1" toLane="1" via=":rS_0_1" dir="r" state="m" visibility="9.00"/>
    <connection from="W_in" to="ring_WS" fromLane="0" toLane="0" via=":rW_4_0" dir="r" state="m" visibility="9.00"/>
    <connection from="W_in" to="ring_WS" fromLane="1" toLane="1" via=":rW_4_1" dir="r" state="m" visibility="9.00"/>
    <connection from="ring_EN" to="N_out" fromLane="0" toLane="0" via=":rN_2_0" dir="r" state="M"/>
    <connection from="ring_EN" to="N_out" fromLane="0" toLane="1" via=":rN_2_1" dir="r" state="M"/>
    <connection from="ring_EN" to="ring_NW" fromLane="0" toLane="0" via=":rN_4_0" dir="s" state="M"/>
    <connection from="ring_EN" to="ring_NW" fromLane="1" toLane="1" via=":rN_4_1" dir="s" state="M"/>
    <connection from="ring_NW" to="W_out" fromLane="0" toLane="0" via=":rW_0_0" dir="r" state="M"/>
    <connection from="ring_NW" to="W_out" fromLane="0" toLane="1" via=":rW_0_1" dir="r" state="M"/>
    <connection from="ring_NW" to="ring_WS" fromLane="0" toLane="0" via=":rW_2_0" dir="s" state="M"/>
    <connection from="ring_NW" to="ring_WS" fromLane="1" toLane="1" via=":rW_2_1" dir="s" state="M"/>
    <connection from="ring_SE" to="E_out" fromLane="0" toLane="0" via=":rE_2_0" dir="r" state="M"/>
    <connection from="ring_SE" to="E_out" fromLane="0" toLane="1" via=":rE_2_1" dir="r" state="M"/>
    <connection from="ring_SE" to="ring_EN" fromLane="0" toLane="0" via=":rE_4_0" dir="s" state="M"/>
    <connection from="ring_SE" to="ring_EN" fromLane="1" toLane="1" via=":rE_4_1" dir="s" state="M"/>
    <connection from="ring_WS" to="S_out" fromLane="0" toLane="0" via=":rS_2_0" dir="r" state="M"/>
    <connection from="ring_WS" to="S_out" fromLane="0" toLane="1" via=":rS_2_1" dir="r" state="M"/>
    <connection from="ring_WS" to="ring_SE" fromLane="0" toLane="0" via=":rS_4_0" dir="s" state="M"/>
    <connection from="ring_WS" to="ring_SE" fromLane="1" toLane="1" via=":rS_4_1" dir="s" state="M"/>

    <connection from=":rE_0" to="ring_EN" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rE_0" to="ring_EN" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":rE_2" to="E_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rE_2" to="E_out" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":rE_4" to="ring_EN" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":rE_4" to="ring_EN" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":rN_0" to="ring_NW" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rN_0" to="ring_NW" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":rN_2" to="N_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rN_2" to="N_out" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":rN_4" to="ring_NW" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":rN_4" to="ring_NW" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":rS_0" to="ring_SE" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rS_0" to="ring_SE" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":rS_2" to="S_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rS_2" to="S_out" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":rS_4" to="ring_SE" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":rS_4" to="ring_SE" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":rW_0" to="W_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rW_0" to="W_out" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":rW_2" to="ring_WS" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":rW_2" to="ring_WS" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":rW_4" to="ring_WS" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":rW_4" to="ring_WS" fromLane="1" toLane="1" dir="r" state="M"/>

    <roundabout nodes="rE rN rS rW" edges="ring_EN ring_NW ring_SE ring_WS"/>

</net>
