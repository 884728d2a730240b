<?xml version="1.0" encoding="UTF-8"?>
<!-- intersection: 4 arms of 200 m, 2 lanes each way, fixed-time signal at C. -->
<nodes>
    <node id="C" x="0.0" y="0.0" type="traffic_light" tlType="static"/>
    <node id="N" x="0.0" y="200.0" type="priority"/>
    <node id="S" x="0.0" y="-200.0" type="priority"/>
    <node id="E" x="200.0" y="0.0" type="priority"/>
    <node id="W" x="-200.0" y="0.0" type="priority"/>
</nodes>
