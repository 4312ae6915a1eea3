<?xml version="1.0" encoding="UTF-8" ?>
<!-- The toy biped: hold the initial pose (tests/data/toyrobot/__init__.py INITIAL_POSE) for 3 s. -->
<GLOBAL_DEF robot="toy">
  <DEFINE>
    <JOINT_DEF number="0"> trunk_pitch </JOINT_DEF>
  </DEFINE>
  <MOTION_DEF>
    <SEQ id="HOLD" comment="Stand still in the initial pose">
      <JOINT id="trunk_pitch"> 0 </JOINT>
      <TIME_DEF type="explicit"> 3.0 </TIME_DEF>
    </SEQ>
  </MOTION_DEF>
</GLOBAL_DEF>
