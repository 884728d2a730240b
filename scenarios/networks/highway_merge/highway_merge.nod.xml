<?xml version="1.0" encoding="UTF-8"?>
<!-- highway-merge: 3-lane motorway (about 2 km) with a 1-lane on-ramp joining through a
     250 m acceleration lane. Source of truth for highway_merge.net.xml (see scenarios/netgen.py). -->
<nodes>
    <node id="W" x="0.0" y="0.0" type="priority"/>
    <node id="M1" x="1000.0" y="0.0" type="priority"/>
    <node id="M2" x="1250.0" y="0.0" type="priority"/>
    <node id="E" x="2000.0" y="0.0" type="priority"/>
    <node id="R" x="600.0" y="-120.0" type="priority"/>
</nodes>
