<?xml version="1.0" encoding="UTF-8" ?>
<!-- HOAP-2: shift the weight from foot to foot with both soles flat on the ground (no foot lift),
     for the ZMP = CoP check. Both legs take the same angles (their axes are the same on both
     sides, so the legs stay translates of each other and both soles stay on the ground):
     hip roll hip_2 = -0.2 rad puts the CoM 30 mm toward the left foot, +0.2 toward the right.
     The hip roll axis follows the hip pitch (-20 deg in this crouch), so it also yaws the leg by
     0.2 sin 20 deg; the hip yaw hip_1, ankle pitch ankle_1 and ankle roll ankle_2 below are the
     values that keep each sole exactly parallel to the pelvis (and the pelvis level), solved by
     forward kinematics on sim/models/hoap2.xml (ankle_2 = -hip_2 alone leaves the soles tilted
     0.7 deg in roll, 0.4 deg in pitch and 3.9 deg in yaw). Between two via points the blend
     leaves them within 0.1 deg; the shift from side to side passes through the initial pose. -->
<GLOBAL_DEF robot="hoap2">
  <DEFINE>
    <JOINT_DEF number="0"> left_hip_1 </JOINT_DEF>
    <JOINT_DEF number="1"> right_hip_1 </JOINT_DEF>
    <JOINT_DEF number="2"> left_hip_2 </JOINT_DEF>
    <JOINT_DEF number="3"> right_hip_2 </JOINT_DEF>
    <JOINT_DEF number="4"> left_ankle_1 </JOINT_DEF>
    <JOINT_DEF number="5"> right_ankle_1 </JOINT_DEF>
    <JOINT_DEF number="6"> left_ankle_2 </JOINT_DEF>
    <JOINT_DEF number="7"> right_ankle_2 </JOINT_DEF>
  </DEFINE>
  <MOTION_DEF>
    <SEQ id="SHIFT_LEFT" comment="Move the weight over the left foot, hold">
      <JOINT id="left_hip_1"> 0.06922 0.06922 </JOINT>
      <JOINT id="right_hip_1"> 0.06922 0.06922 </JOINT>
      <JOINT id="left_hip_2"> -0.2 -0.2 </JOINT>
      <JOINT id="right_hip_2"> -0.2 -0.2 </JOINT>
      <JOINT id="left_ankle_1"> -0.34254 -0.34254 </JOINT>
      <JOINT id="right_ankle_1"> -0.34254 -0.34254 </JOINT>
      <JOINT id="left_ankle_2"> 0.18779 0.18779 </JOINT>
      <JOINT id="right_ankle_2"> 0.18779 0.18779 </JOINT>
      <TIME_DEF type="explicit"> 1.5 2.5 </TIME_DEF>
    </SEQ>
    <SEQ id="SHIFT_RIGHT" comment="Move the weight across to the right foot through the initial pose, hold">
      <JOINT id="left_hip_1"> 0 -0.06922 -0.06922 </JOINT>
      <JOINT id="right_hip_1"> 0 -0.06922 -0.06922 </JOINT>
      <JOINT id="left_hip_2"> 0 0.2 0.2 </JOINT>
      <JOINT id="right_hip_2"> 0 0.2 0.2 </JOINT>
      <JOINT id="left_ankle_1"> -0.34907 -0.34254 -0.34254 </JOINT>
      <JOINT id="right_ankle_1"> -0.34907 -0.34254 -0.34254 </JOINT>
      <JOINT id="left_ankle_2"> 0 -0.18779 -0.18779 </JOINT>
      <JOINT id="right_ankle_2"> 0 -0.18779 -0.18779 </JOINT>
      <TIME_DEF type="interval"> 1.25 1.25 1.0 </TIME_DEF>
    </SEQ>
    <SEQ id="CENTER" comment="Back to the initial pose on both feet, hold">
      <JOINT id="left_hip_1"> 0 0 </JOINT>
      <JOINT id="right_hip_1"> 0 0 </JOINT>
      <JOINT id="left_hip_2"> 0 0 </JOINT>
      <JOINT id="right_hip_2"> 0 0 </JOINT>
      <JOINT id="left_ankle_1"> -0.34907 -0.34907 </JOINT>
      <JOINT id="right_ankle_1"> -0.34907 -0.34907 </JOINT>
      <JOINT id="left_ankle_2"> 0 0 </JOINT>
      <JOINT id="right_ankle_2"> 0 0 </JOINT>
      <TIME_DEF type="explicit"> 1.5 2.5 </TIME_DEF>
    </SEQ>
  </MOTION_DEF>
  <PLAY>
    <ITEM seq="SHIFT_LEFT" repeat="1"/>
    <ITEM seq="SHIFT_RIGHT" repeat="1"/>
    <ITEM seq="CENTER" repeat="1"/>
  </PLAY>
</GLOBAL_DEF>
