<?xml version="1.0" encoding="UTF-8" ?>
<!-- HOAP-2: hold the initial pose (sim/robots/hoap2.py INITIAL_POSE, the Webots walk's crouch) for 5 s. -->
<GLOBAL_DEF robot="hoap2">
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
