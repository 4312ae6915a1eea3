<?xml version="1.0" encoding="UTF-8" ?>
<!-- Shift the weight from foot to foot while standing, lifting each foot briefly.
     Both legs roll by the same angle (hip_3 and ankle_2 opposite), so pelvis and soles stay level;
     a lift bends hip, knee and ankle pitch of the unloaded leg by 0.15 / 0.3 / 0.15 rad (about 10 mm). -->
<GLOBAL_DEF>
  <DEFINE>
    <JOINT_DEF number="0"> left_hip_3 </JOINT_DEF>
    <JOINT_DEF number="1"> right_hip_3 </JOINT_DEF>
    <JOINT_DEF number="2"> left_ankle_2 </JOINT_DEF>
    <JOINT_DEF number="3"> right_ankle_2 </JOINT_DEF>
    <JOINT_DEF number="4"> left_hip_2 </JOINT_DEF>
    <JOINT_DEF number="5"> left_knee </JOINT_DEF>
    <JOINT_DEF number="6"> left_ankle_1 </JOINT_DEF>
    <JOINT_DEF number="7"> right_hip_2 </JOINT_DEF>
    <JOINT_DEF number="8"> right_knee </JOINT_DEF>
    <JOINT_DEF number="9"> right_ankle_1 </JOINT_DEF>
  </DEFINE>
  <MOTION_DEF>
    <SEQ id="SHIFT_LEFT" comment="Move the weight over the left foot">
      <JOINT id="left_hip_3"> -0.24 -0.24 </JOINT>
      <JOINT id="right_hip_3"> 0.24 0.24 </JOINT>
      <JOINT id="left_ankle_2"> 0.24 0.24 </JOINT>
      <JOINT id="right_ankle_2"> -0.24 -0.24 </JOINT>
      <TIME_DEF type="explicit"> 1.5 2.0 </TIME_DEF>
    </SEQ>
    <SEQ id="LIFT_RIGHT" comment="Lift the right foot, hold, put it down">
      <JOINT id="right_hip_2"> 0.4 0.4 0.25 </JOINT>
      <JOINT id="right_knee"> 0.8 0.8 0.5 </JOINT>
      <JOINT id="right_ankle_1"> 0.4 0.4 0.25 </JOINT>
      <TIME_DEF type="interval"> 0.6 0.4 1.0 </TIME_DEF>
    </SEQ>
    <SEQ id="SHIFT_RIGHT" comment="Move the weight across to the right foot">
      <JOINT id="left_hip_3"> 0.24 0.24 </JOINT>
      <JOINT id="right_hip_3"> -0.24 -0.24 </JOINT>
      <JOINT id="left_ankle_2"> -0.24 -0.24 </JOINT>
      <JOINT id="right_ankle_2"> 0.24 0.24 </JOINT>
      <TIME_DEF type="interval"> 2.5 0.5 </TIME_DEF>
    </SEQ>
    <SEQ id="LIFT_LEFT" comment="Lift the left foot, hold, put it down">
      <JOINT id="left_hip_2"> 0.4 0.4 0.25 </JOINT>
      <JOINT id="left_knee"> 0.8 0.8 0.5 </JOINT>
      <JOINT id="left_ankle_1"> 0.4 0.4 0.25 </JOINT>
      <TIME_DEF type="interval"> 0.6 0.4 1.0 </TIME_DEF>
    </SEQ>
    <SEQ id="CENTER" comment="Back to both feet">
      <JOINT id="left_hip_3"> 0 </JOINT>
      <JOINT id="right_hip_3"> 0 </JOINT>
      <JOINT id="left_ankle_2"> 0 </JOINT>
      <JOINT id="right_ankle_2"> 0 </JOINT>
      <TIME_DEF type="explicit"> 1.5 </TIME_DEF>
    </SEQ>
  </MOTION_DEF>
  <PLAY>
    <ITEM seq="SHIFT_LEFT" repeat="1"/>
    <ITEM seq="LIFT_RIGHT" repeat="1"/>
    <ITEM seq="SHIFT_RIGHT" repeat="1"/>
    <ITEM seq="LIFT_LEFT" repeat="1"/>
    <ITEM seq="CENTER" repeat="1"/>
  </PLAY>
</GLOBAL_DEF>
