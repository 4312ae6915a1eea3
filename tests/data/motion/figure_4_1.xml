<?xml version="1.0" encoding="UTF-8" ?>
<GLOBAL_DEF>
  <!-- Figure 4.1 of Bachar (2004), with real Table 3.3 joint names and no PLAY element. -->
  <DEFINE>
    <JOINT_DEF number="0"> left_knee </JOINT_DEF>
    <JOINT_DEF number="1"> left_ankle_1 </JOINT_DEF>
    <JOINT_DEF number="2"> right_hip_2 </JOINT_DEF>
    <JOINT_DEF number="3"> right_ankle_1 </JOINT_DEF>
  </DEFINE>
  <MOTION_DEF>
    <SEQ id="FIRST_STEP" comment="Start from standing; right leg forward">
      <JOINT id="left_knee"> 0.2 0.15 0 </JOINT>
      <JOINT id="left_ankle_1"> -0.3 -0.3 -0.3 </JOINT>
      <TIME_DEF type="interval"> 0.512 </TIME_DEF>
    </SEQ>

    <SEQ id="WALK_LEFT" comment="Start left leg behind; move forward">
      <JOINT id="right_hip_2"> -0.07 -0.16 0 </JOINT>
      <JOINT id="right_ankle_1"> -0.3 -0.3 -0.3 </JOINT>
      <TIME_DEF type="explicit"> 0.512 1.024 1.280 </TIME_DEF>
    </SEQ>
  </MOTION_DEF>
</GLOBAL_DEF>
