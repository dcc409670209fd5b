<!--
  Articulated underground LHD loader, 14-t payload class (defaults: see README.md beside this
  file for every dimension, mass and limit and where it comes from).

  Frames: x forward, y left, z up. The root body `rear_frame` carries the free joint; its origin is
  the articulation hinge axis at wheel-axle height (wheel radius above the ground). The front frame
  turns about that vertical hinge: a positive articulation angle turns the machine to the left.

  Actuators (all "hydraulic-like": the control is a rate, the activation the commanded position):
    drive         integrated-acceleration velocity servo on the mean wheel speed (equal torque
                  to every wheel), with limited-slip differentials: viscous couplings (damped
                  tendons) across each axle and between the axles pass torque to the slower
                  wheels, so a wheel off the ground does not take all the drive. ctrl = wheel
                  angular acceleration command [rad/s^2], act = commanded wheel speed [rad/s].
    articulation  steering cylinders as an integrated-velocity servo on the hinge.
                  ctrl = articulation rate [rad/s], act = commanded angle [rad].
    lift, tilt    lift and tilt cylinders (spatial tendons between their pivots).
                  ctrl = extension rate [m/s], act = commanded cylinder length [m].
  The Table 1 limits (speed, acceleration, articulation rate and angle) are the control and
  activation ranges below. This file is the machine as simulated with the default LhdCfg and
  RadarCfg (a test compiles both and compares); lhd_mujoco.machine.lhd rewrites them only for a
  changed config, and `lhd scene export` writes any composed scene as one MJCF.

  Contact bits: vehicle geoms contype=2 conaffinity=1, tunnel geoms contype=1 conaffinity=2, so
  only vehicle-tunnel contacts are generated and the machine never collides with itself.
-->
<mujoco model="lhd">
  <compiler angle="degree" autolimits="true"/>

  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="lhd">
      <geom contype="2" conaffinity="1" friction="0.8 0.005 0.0001" solref="0.02 1"/>
      <joint damping="0" armature="0"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0" material="lhd_yellow"/>
        <default class="visual_dark">
          <geom material="lhd_dark"/>
        </default>
        <default class="visual_glass">
          <geom material="lhd_glass"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" density="0" rgba="0.9 0.3 0.2 0.4"/>
        <default class="tyre">
          <geom type="ellipsoid" size="0.875 0.875 0.335" zaxis="0 1 0" condim="3"
                friction="0.9 0.005 0.0001" priority="1"/>
        </default>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0" armature="60" damping="50"/>
      </default>
      <default class="zbar">
        <joint type="hinge" axis="0 1 0" damping="2000"/>
      </default>
      <default class="radar">
        <!-- 9 rays a fan; fovy makes the outermost pixel centre the fan's half angle -->
        <camera resolution="9 1" fovy="5.2099"/>
      </default>
      <site group="4" size="0.05" rgba="0.2 0.8 1 1"/>
    </default>
  </default>

  <asset>
    <material name="lhd_yellow" rgba="0.93 0.68 0.08 1" specular="0.3"/>
    <material name="lhd_dark" rgba="0.12 0.12 0.12 1" specular="0.1"/>
    <material name="lhd_glass" rgba="0.35 0.55 0.7 1" specular="0.8"/>
  </asset>

  <worldbody>
    <body name="rear_frame" childclass="lhd" pos="0 0 0.875">
      <freejoint name="root"/>
      <!-- chase view: 9 m behind the hinge, 3.5 m above the floor, looking along the machine -->
      <camera name="chase" pos="-9 0 2.6" xyaxes="0 -1 0 0.183 0 0.983" fovy="60"/>
      <!-- engine, transmission, counterweight, cab: centre of mass behind the rear axle -->
      <inertial pos="-3.3 0 0.325" mass="17000" diaginertia="14167 45900 50887"/>
      <geom name="rear_chassis" class="collision" type="box" pos="-2.95 0 0.075" size="2.65 0.6 0.5"/>
      <geom name="rear_hood" class="collision" type="box" pos="-4.3 0 0.525" size="1.3 1.3 0.8"/>
      <geom name="rear_fenders" class="collision" type="box" pos="-2.0 0 1.05" size="1.0 1.3 0.075"/>
      <geom name="cab" class="collision" type="box" pos="-1.9 0.7 1.35" size="1.0 0.6 0.225"/>
      <geom name="rear_hitch" class="collision" type="box" pos="-0.35 0 0" size="0.35 0.45 0.35"/>
      <geom name="rear_chassis_vis" class="visual" type="box" pos="-2.95 0 0.075" size="2.65 0.6 0.5"/>
      <geom name="rear_hood_vis" class="visual" type="box" pos="-4.3 0 0.525" size="1.3 1.3 0.8"/>
      <geom name="rear_grille_vis" class="visual_dark" type="box" pos="-5.61 0 0.6" size="0.02 1.0 0.55"/>
      <geom name="rear_fenders_vis" class="visual" type="box" pos="-2.0 0 1.05" size="1.0 1.3 0.075"/>
      <geom name="cab_vis" class="visual" type="box" pos="-1.9 0.7 1.25" size="1.0 0.6 0.125"/>
      <geom name="cab_roof_vis" class="visual_dark" type="box" pos="-1.9 0.7 1.55" size="1.05 0.65 0.03"/>
      <geom name="cab_window_vis" class="visual_glass" type="box" pos="-1.9 0.7 1.43" size="0.95 0.58 0.09"/>
      <geom name="rear_hitch_vis" class="visual_dark" type="box" pos="-0.35 0 0" size="0.35 0.45 0.35"/>
      <site name="rear_axle" pos="-2.0 0 0"/>
      <site name="hinge" pos="0 0 0"/>
      <site name="rear_end" pos="-5.6 0 0"/>

      <body name="rear_left_wheel" pos="-2.0 0.975 0">
        <inertial pos="0 0 0" mass="1100" diaginertia="252 421 252"/>
        <joint name="rear_left_wheel" class="wheel"/>
        <geom name="rear_left_tyre" class="tyre"/>
        <geom name="rear_left_tyre_vis" class="visual_dark" type="cylinder" size="0.875 0.335" zaxis="0 1 0"/>
        <geom name="rear_left_rim_vis" class="visual" type="cylinder" size="0.49875 0.34" zaxis="0 1 0"/>
      </body>
      <body name="rear_right_wheel" pos="-2.0 -0.975 0">
        <inertial pos="0 0 0" mass="1100" diaginertia="252 421 252"/>
        <joint name="rear_right_wheel" class="wheel"/>
        <geom name="rear_right_tyre" class="tyre"/>
        <geom name="rear_right_tyre_vis" class="visual_dark" type="cylinder" size="0.875 0.335" zaxis="0 1 0"/>
        <geom name="rear_right_rim_vis" class="visual" type="cylinder" size="0.49875 0.34" zaxis="0 1 0"/>
      </body>

      <body name="front_frame" pos="0 0 0">
        <joint name="articulation" type="hinge" axis="0 0 1" range="-38 38" damping="2e4"/>
        <inertial pos="1.6 0 0.2" mass="8000" diaginertia="3207 7500 7707"/>
        <geom name="front_chassis" class="collision" type="box" pos="1.65 0 0.1" size="1.35 0.45 0.525"/>
        <geom name="front_fenders" class="collision" type="box" pos="1.8 0 1.04" size="0.9 1.3 0.065"/>
        <geom name="boom_tower" class="collision" type="box" pos="0.7 0 1.1" size="0.3 0.45 0.45"/>
        <geom name="front_hitch" class="collision" type="box" pos="0.3 0 0" size="0.3 0.4 0.3"/>
        <geom name="front_chassis_vis" class="visual" type="box" pos="1.65 0 0.1" size="1.35 0.45 0.525"/>
        <geom name="front_fenders_vis" class="visual" type="box" pos="1.8 0 1.04" size="0.9 1.3 0.065"/>
        <geom name="boom_tower_vis" class="visual" type="box" pos="0.7 0 1.1" size="0.3 0.45 0.45"/>
        <geom name="front_hitch_vis" class="visual_dark" type="box" pos="0.3 0 0" size="0.3 0.4 0.3"/>
        <geom name="lift_cylinder_vis" class="visual_dark" type="capsule" fromto="0.7 0 0.025 1.9 0 0.782" size="0.09"/>
        <site name="front_axle" pos="1.8 0 0"/>
        <site name="lift_base" pos="0.7 0 0.025"/>
        <site name="tilt_base" pos="0.646 0 1.198"/>
        <!-- radar origins: a horizontal fan of rangefinder rays each (lhd_mujoco.machine.radar) -->
        <camera name="radar_front" class="radar" pos="5.35 0 0.325" xyaxes="0 -1 0 0 0 1" fovy="20.2435"/>
        <camera name="radar_left" class="radar" pos="3.0 0 1.725" xyaxes="1 0 0 0 0 1"/>
        <camera name="radar_right" class="radar" pos="3.0 0 1.725" xyaxes="-1 0 0 0 0 1"/>

        <body name="front_left_wheel" pos="1.8 0.975 0">
          <inertial pos="0 0 0" mass="1100" diaginertia="252 421 252"/>
          <joint name="front_left_wheel" class="wheel"/>
          <geom name="front_left_tyre" class="tyre"/>
          <geom name="front_left_tyre_vis" class="visual_dark" type="cylinder" size="0.875 0.335" zaxis="0 1 0"/>
          <geom name="front_left_rim_vis" class="visual" type="cylinder" size="0.49875 0.34" zaxis="0 1 0"/>
        </body>
        <body name="front_right_wheel" pos="1.8 -0.975 0">
          <inertial pos="0 0 0" mass="1100" diaginertia="252 421 252"/>
          <joint name="front_right_wheel" class="wheel"/>
          <geom name="front_right_tyre" class="tyre"/>
          <geom name="front_right_tyre_vis" class="visual_dark" type="cylinder" size="0.875 0.335" zaxis="0 1 0"/>
          <geom name="front_right_rim_vis" class="visual" type="cylinder" size="0.49875 0.34" zaxis="0 1 0"/>
        </body>

        <!-- Z-bar linkage: boom -> bucket, boom -> bell crank -> tilt link, closed on the bucket -->
        <body name="boom" pos="0.7 0 1.425">
          <joint name="boom" class="zbar" range="-50 10"/>
          <inertial pos="1.4 0 -0.75" mass="3000" diaginertia="342 2568 2828"/>
          <geom name="boom_left" class="collision" type="capsule" fromto="0 0.55 0 2.8 0.55 -1.5" size="0.14"/>
          <geom name="boom_right" class="collision" type="capsule" fromto="0 -0.55 0 2.8 -0.55 -1.5" size="0.14"/>
          <geom name="boom_left_vis" class="visual" type="capsule" fromto="0 0.55 0 2.8 0.55 -1.5" size="0.14"/>
          <geom name="boom_right_vis" class="visual" type="capsule" fromto="0 -0.55 0 2.8 -0.55 -1.5" size="0.14"/>
          <geom name="boom_tube_vis" class="visual" type="capsule" fromto="1.5 -0.55 -0.8 1.5 0.55 -0.8" size="0.12"/>
          <site name="lift_rod" pos="1.2 0 -0.643"/>

          <body name="bucket" pos="2.8 0 -1.5" euler="0 -40 0">
            <joint name="bucket" class="zbar" range="-20 140"/>
            <inertial pos="0.6 0 -0.15" mass="4500" diaginertia="3379 1928 3619"/>
            <geom name="bucket_floor" class="collision" type="box" pos="0.9 0 -0.55" size="0.85 1.3 0.04"/>
            <geom name="bucket_back" class="collision" type="box" pos="0.05 0 0.2" size="0.04 1.3 0.75"/>
            <geom name="bucket_side_left" class="collision" type="box" pos="0.75 1.27 0" size="0.7 0.03 0.55"/>
            <geom name="bucket_side_right" class="collision" type="box" pos="0.75 -1.27 0" size="0.7 0.03 0.55"/>
            <geom name="bucket_floor_vis" class="visual" type="box" pos="0.9 0 -0.55" size="0.85 1.3 0.04"/>
            <geom name="bucket_back_vis" class="visual" type="box" pos="0.05 0 0.2" size="0.04 1.3 0.75"/>
            <geom name="bucket_side_left_vis" class="visual" type="box" pos="0.75 1.27 0" size="0.7 0.03 0.55"/>
            <geom name="bucket_side_right_vis" class="visual" type="box" pos="0.75 -1.27 0" size="0.7 0.03 0.55"/>
            <geom name="bucket_lip_vis" class="visual_dark" type="box" pos="1.75 0 -0.52" size="0.06 1.3 0.05"/>
            <geom name="bucket_bracket_vis" class="visual_dark" type="box" pos="0.0 0 0.424" size="0.08 0.12 0.08"/>
            <site name="bucket_link" pos="0.003 0 0.424"/>
            <site name="bucket_lip" pos="1.75 0 -0.55"/>
          </body>

          <body name="bell_crank" pos="1.351 0 -0.333">
            <joint name="bell_crank" class="zbar"/>
            <inertial pos="0.05 0 -0.26" mass="400" diaginertia="60 60 5"/>
            <geom name="bell_crank_vis" class="visual" type="capsule" fromto="0.18 0 0.426 -0.071 0 -0.956" size="0.1"/>
            <site name="tilt_rod" pos="0.18 0 0.426"/>

            <body name="tilt_link" pos="-0.071 0 -0.956">
              <joint name="tilt_link" class="zbar"/>
              <inertial pos="0.625 0 0.058" mass="200" diaginertia="1.2 26 26"/>
              <geom name="tilt_link_vis" class="visual_dark" type="capsule" fromto="0 0 0 1.25 0 0.116" size="0.07"/>
              <site name="link_end" pos="1.25 0 0.116"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- the mean wheel angle: a velocity servo on it gives every wheel the same torque -->
    <fixed name="drive">
      <joint joint="front_left_wheel" coef="0.25"/>
      <joint joint="front_right_wheel" coef="0.25"/>
      <joint joint="rear_left_wheel" coef="0.25"/>
      <joint joint="rear_right_wheel" coef="0.25"/>
    </fixed>
    <!-- limited-slip differentials (viscous couplings): torque from the faster to the slower
         wheel of each axle, and between the axles, in proportion to their speed difference,
         so a wheel off the ground cannot take all the drive; turning (a few tenths of a rad/s
         between the wheels) costs a little -->
    <fixed name="front_differential" damping="40000">
      <joint joint="front_left_wheel" coef="1"/>
      <joint joint="front_right_wheel" coef="-1"/>
    </fixed>
    <fixed name="rear_differential" damping="40000">
      <joint joint="rear_left_wheel" coef="1"/>
      <joint joint="rear_right_wheel" coef="-1"/>
    </fixed>
    <fixed name="centre_differential" damping="40000">
      <joint joint="front_left_wheel" coef="0.5"/>
      <joint joint="front_right_wheel" coef="0.5"/>
      <joint joint="rear_left_wheel" coef="-0.5"/>
      <joint joint="rear_right_wheel" coef="-0.5"/>
    </fixed>
    <spatial name="lift_cylinder" width="0.08" rgba="0.15 0.15 0.15 1">
      <site site="lift_base"/>
      <site site="lift_rod"/>
    </spatial>
    <spatial name="tilt_cylinder" width="0.08" rgba="0.15 0.15 0.15 1">
      <site site="tilt_base"/>
      <site site="tilt_rod"/>
    </spatial>
  </tendon>

  <equality>
    <!-- closes the Z-bar loop: tilt link end pinned to the bucket's link bracket -->
    <connect name="zbar_loop" site1="link_end" site2="bucket_link" solref="0.01 1" solimp="0.99 0.999 0.001"/>
  </equality>


  <actuator>
    <general name="drive" tendon="drive" dyntype="integrator" gaintype="fixed" gainprm="2e6"
             biastype="affine" biasprm="0 0 -2e6" ctrlrange="-1.7143 1.7143"
             actlimited="true" actrange="-1.9048 1.9048" forcerange="-2.5e5 2.5e5"/>
    <intvelocity name="articulation" joint="articulation" kp="5e6" kv="1e6"
                 ctrlrange="-0.349066 0.349066" actrange="-0.663225 0.663225" forcerange="-8e5 8e5"/>
    <intvelocity name="lift" tendon="lift_cylinder" kp="3e7" kv="2.5e6"
                 ctrlrange="-0.1 0.1" actrange="1.3 2.25" forcerange="-2e6 2e6"/>
    <intvelocity name="tilt" tendon="tilt_cylinder" kp="1.5e7" kv="1.5e6"
                 ctrlrange="-0.1 0.1" actrange="1.3 1.75" forcerange="-1.5e6 1.5e6"/>
  </actuator>

  <!-- The radar (the paper's box traces, lhd_mujoco.machine.radar): one rangefinder ray per
       camera pixel, cut off at the detection box's reach. The environment casts the same rays
       at the control rate instead (identical readings, faster) and compiles these only with
       SimCfg.radar_sensors. -->
  <sensor>
    <rangefinder name="radar_front" camera="radar_front" cutoff="8" data="dist"/>
    <rangefinder name="radar_left" camera="radar_left" cutoff="4.2567" data="dist"/>
    <rangefinder name="radar_right" camera="radar_right" cutoff="4.2567" data="dist"/>
  </sensor>
</mujoco>
