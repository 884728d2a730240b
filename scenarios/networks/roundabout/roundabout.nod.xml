<?xml version="1.0" encoding="UTF-8"?>
<!-- roundabout: 2-lane ring (radius 25 m) with 4 two-lane arms of about 175 m. -->
<nodes>
    <node id="rE" x="25.00" y="0.00" type="priority"/>
    <node id="oE" x="200.00" y="0.00" type="priority"/>
    <node id="rN" x="0.00" y="25.00" type="priority"/>
    <node id="oN" x="0.00" y="200.00" type="priority"/>
    <node id="rW" x="-25.00" y="0.00" type="priority"/>
    <node id="oW" x="-200.00" y="0.00" type="priority"/>
    <node id="rS" x="-0.00" y="-25.00" type="priority"/>
    <node id="oS" x="-0.00" y="-200.00" type="priority"/>
</nodes>
