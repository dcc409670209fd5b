<!-- The LHD on a flat floor with light: loads on its own in MuJoCo's viewer. -->
<mujoco model="lhd scene">
  <include file="lhd.xml"/>

  <statistic center="0 0 1.5" extent="12"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="135" elevation="-20"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.3 0.35" rgb2="0.05 0.05 0.05" width="512" height="512"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.35 0.32 0.3"
             rgb2="0.28 0.26 0.24" markrgb="0.5 0.5 0.5" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="0.5 0.5" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 12" dir="0 0 -1" directional="true"/>
    <geom name="floor_0" type="plane" size="0 0 0.05" material="groundplane" contype="1" conaffinity="2"
          friction="0.9 0.005 0.0001"/>
  </worldbody>

  <keyframe>
    <!-- home: at rest on the floor, articulation straight, bucket in the carry pose -->
    <key name="home" qpos="0 0 0.875 1 0 0 0 0 0 0 0 0 0 0 0 0" act="0 0 1.41882 1.61698"/>
  </keyframe>
</mujoco>
