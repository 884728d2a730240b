<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane 0 of hw_acc is the acceleration lane: fed by the ramp, it ends at M2 (no successor),
     so ramp vehicles must change left within 250 m. -->
<connections>
    <connection from="ramp" to="hw_acc" fromLane="0" toLane="0"/>
    <connection from="hw_in" to="hw_acc" fromLane="0" toLane="1"/>
    <connection from="hw_in" to="hw_acc" fromLane="1" toLane="2"/>
    <connection from="hw_in" to="hw_acc" fromLane="2" toLane="3"/>
    <connection from="hw_acc" to="hw_out" fromLane="1" toLane="0"/>
    <connection from="hw_acc" to="hw_out" fromLane="2" toLane="1"/>
    <connection from="hw_acc" to="hw_out" fromLane="3" toLane="2"/>
</connections>
