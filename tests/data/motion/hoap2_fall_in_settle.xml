<?xml version="1.0" encoding="UTF-8"?>
<!-- HOAP-2 bent 90 deg forward at the waist from the start: it falls on its face while the start pose settles. -->
<GLOBAL_DEF robot="hoap2"><DEFINE><JOINT_DEF number="0"> back_1 </JOINT_DEF></DEFINE>
<START_POSE><JOINT id="back_1"> 1.5708 </JOINT></START_POSE>
<MOTION_DEF><SEQ id="HOLD"><JOINT id="back_1"> 1.5708 </JOINT><TIME_DEF type="explicit"> 1.0 </TIME_DEF></SEQ></MOTION_DEF></GLOBAL_DEF>
