<?xml version="1.0" encoding="UTF-8" ?>
<!-- Hold the initial pose (sim/robot.py INITIAL_POSE) for 5 s. -->
<GLOBAL_DEF>
  <DEFINE>
    <JOINT_DEF number="0"> back_1 </JOINT_DEF>
  </DEFINE>
  <MOTION_DEF>
    <SEQ id="HOLD" comment="Stand still in the initial pose">
      <JOINT id="back_1"> 0 </JOINT>
      <TIME_DEF type="explicit"> 5.0 </TIME_DEF>
    </SEQ>
  </MOTION_DEF>
</GLOBAL_DEF>
