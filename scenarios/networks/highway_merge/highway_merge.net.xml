<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T08:38:35.709581+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="highway_merge.nod.xml"/>
        <edge-files value="highway_merge.edg.xml"/>
        <connection-files value="highway_merge.con.xml"/>
    </input>

    <output>
        <output-file value="highway_merge.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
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

    <location netOffset="0.00,0.00" convBoundary="0.00,-120.00,2000.00,0.00" origBoundary="0.00,-120.00,2000.00,0.00" projParameter="!"/>

    <edge id=":M1_0" function="internal">
        <lane id=":M1_0_0" index="0" speed="25.57" length="3.50" width="3.50" shape="963.57,-12.75 964.57,-12.47 965.27,-12.32 965.98,-12.26 967.01,-12.25"/>
    </edge>
    <edge id=":M1_1" function="internal">
        <lane id=":M1_1_0" index="0" speed="33.33" length="3.51" width="3.50" shape="963.50,-8.75 967.01,-8.75"/>
        <lane id=":M1_1_1" index="1" speed="33.33" length="3.51" width="3.50" shape="963.50,-5.25 967.01,-5.25"/>
        <lane id=":M1_1_2" index="2" speed="33.33" length="3.51" width="3.50" shape="963.50,-1.75 967.01,-1.75"/>
    </edge>
    <edge id=":M2_0" function="internal">
        <lane id=":M2_0_0" index="0" speed="33.33" length="8.00" width="3.50" shape="1246.00,-8.75 1254.00,-8.75"/>
        <lane id=":M2_0_1" index="1" speed="33.33" length="8.00" width="3.50" shape="1246.00,-5.25 1254.00,-5.25"/>
        <lane id=":M2_0_2" index="2" speed="33.33" length="8.00" width="3.50" shape="1246.00,-1.75 1254.00,-1.75"/>
    </edge>

    <edge id="hw_acc" from="M1" to="M2" priority="3">
        <lane id="hw_acc_0" index="0" speed="33.33" length="278.99" width="3.50" acceleration="1" shape="967.01,-12.25 1246.00,-12.25"/>
        <lane id="hw_acc_1" index="1" speed="33.33" length="278.99" width="3.50" shape="967.01,-8.75 1246.00,-8.75"/>
        <lane id="hw_acc_2" index="2" speed="33.33" length="278.99" width="3.50" shape="967.01,-5.25 1246.00,-5.25"/>
        <lane id="hw_acc_3" index="3" speed="33.33" length="278.99" width="3.50" shape="967.01,-1.75 1246.00,-1.75"/>
    </edge>
    <edge id="hw_in" from="W" to="M1" priority="3">
        <lane id="hw_in_0" index="0" speed="33.33" length="963.50" width="3.50" shape="0.00,-8.75 963.50,-8.75"/>
        <lane id="hw_in_1" index="1" speed="33.33" length="963.50" width="3.50" shape="0.00,-5.25 963.50,-5.25"/>
        <lane id="hw_in_2" index="2" speed="33.33" length="963.50" width="3.50" shape="0.00,-1.75 963.50,-1.75"/>
    </edge>
    <edge id="hw_out" from="M2" to="E" priority="3">
        <lane id="hw_out_0" index="0" speed="33.33" length="746.00" width="3.50" shape="1254.00,-8.75 2000.00,-8.75"/>
        <lane id="hw_out_1" index="1" speed="33.33" length="746.00" width="3.50" shape="1254.00,-5.25 2000.00,-5.25"/>
        <lane id="hw_out_2" index="2" speed="33.33" length="746.00" width="3.50" shape="1254.00,-1.75 2000.00,-1.75"/>
    </edge>
    <edge id="ramp" from="R" to="M1" priority="1">
        <lane id="ramp_0" index="0" speed="22.22" length="379.06" width="3.50" shape="600.50,-121.68 963.57,-12.75"/>
    </edge>

    <junction id="E" type="dead_end" x="2000.00" y="0.00" incLanes="hw_out_0 hw_out_1 hw_out_2" intLanes="" shape="2000.00,-10.50 2000.00,0.00"/>
    <junction id="M1" type="priority" x="1000.00" y="0.00" incLanes="ramp_0 hw_in_0 hw_in_1 hw_in_2" intLanes=":M1_0_0 :M1_1_0 :M1_1_1 :M1_1_2" shape="967.01,0.00 967.01,-14.00 965.91,-14.02 965.52,-14.06 965.14,-14.13 964.69,-14.25 964.08,-14.43 963.07,-11.08 963.50,-10.50 963.50,0.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="M2" type="priority" x="1250.00" y="0.00" incLanes="hw_acc_0 hw_acc_1 hw_acc_2 hw_acc_3" intLanes=":M2_0_0 :M2_0_1 :M2_0_2" shape="1254.00,0.00 1254.00,-10.50 1250.96,-11.41 1249.04,-13.09 1247.81,-13.74 1246.00,-14.00 1246.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="R" type="dead_end" x="600.00" y="-120.00" incLanes="" intLanes="" shape="600.00,-120.00 601.01,-123.35"/>
    <junction id="W" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-10.50"/>

    <connection from="hw_acc" to="hw_out" fromLane="1" toLane="0" via=":M2_0_0" dir="s" state="M"/>
    <connection from="hw_acc" to="hw_out" fromLane="2" toLane="1" via=":M2_0_1" dir="s" state="M"/>
    <connection from="hw_acc" to="hw_out" fromLane="3" toLane="2" via=":M2_0_2" dir="s" state="M"/>
    <connection from="hw_in" to="hw_acc" fromLane="0" toLane="1" via=":M1_1_0" dir="s" state="M"/>
    <connection from="hw_in" to="hw_acc" fromLane="1" toLane="2" via=":M1_1_1" dir="s" state="M"/>
    <connection from="hw_in" to="hw_acc" fromLane="2" toLane="3" via=":M1_1_2" dir="s" state="M"/>
    <connection from="ramp" to="hw_acc" fromLane="0" toLane="0" via=":M1_0_0" dir="s" state="M"/>

    <connection from=":M1_0" to="hw_acc" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":M1_1" to="hw_acc" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":M1_1" to="hw_acc" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":M1_1" to="hw_acc" fromLane="2" toLane="3" dir="s" state="M"/>
    <connection from=":M2_0" to="hw_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":M2_0" to="hw_out" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":M2_0" to="hw_out" fromLane="2" toLane="2" dir="s" state="M"/>

</net>
