<!-- VCRW3: VCRW2 plus an upper-body link hinged at frame 1's centre, driven by a motor
     on that hinge (Section IV of Asano et al., IROS 2022, as read in docs/model.md).

     The same layout as vcrw2.xml (read vcrw1.xml's header for the coordinates), plus the
     body "torso": a child of limb 1 at the frame centre, NOT turned, on hinge "th5" about y.
     The hinge therefore reads theta5 - theta1, and the upper body's axis (local +z) is
     (sin theta5, cos theta5): theta5 is clockwise from the upward normal of the floor.
     Its centre of mass sits at local (0, 0, d5) (Params.d5, default L5).
     Joint order in qpos: x1 z1 th1 th3 th5 x2 z2 th2 th4 (the torso is in limb 1's
     subtree, so it precedes frame 2).

     The motor "hip" has gear -1: the joint torque tau on th5 acts +tau on the torso and
     -tau on limb 1, so ctrl = u puts +u (clockwise) on limb 1 and -u on the upper body,
     as in the paper. Its ctrl is the torque u [N m], limited to ctrlrange -10..10 N m:
     three times the largest torque the paper's controller asks for on the default gait
     (3.0 N m, 20 s from the start), so the law never saturates there, and the bound an
     agent acting on the motor gets (vcrw_mj.gym). In plain MuJoCo the ctrl stays 0 (the
     upper body falls and the walker stops) unless the controller is installed as
     MuJoCo's control callback: vcrw_mj.engine.control.install(model), or `vcrw view vcrw3`.

     Every value is overwritten from Params by vcrw_mj.engine.model.build. -->
<mujoco model="vcrw3">
  <include file="scene.xml"/>

  <compiler angle="degree" autolimits="true"/>
  <!-- Level ground (phi = 0): gravity (g sin phi, 0, -g cos phi), g = 9.81 m/s^2.
       Contact and solver settings: VCRW3's, vcrw_mj.engine.contact.CLOSED_LOOP_DEFAULT
       (implicitfast at 0.5 ms: the controller acts between the two halves of a step;
       the feet's impedance rises from 0.1 at zero penetration to 0.95 at 10 um, so an
       unloading foot's force fades out instead of flickering, docs/vcrw3.md). -->
  <option timestep="0.0005" gravity="0 0 -9.81" cone="elliptic" integrator="implicitfast"
          iterations="100" tolerance="1e-10"/>

  <default>
    <default class="walker">
      <joint limited="false" damping="0" armature="0"/>
      <!-- The bar of a limb: drawn only, no mass (the inertial carries it), no contact. -->
      <default class="limb">
        <geom type="capsule" size="0.008" fromto="0 0 -0.3 0 0 0.3"
              contype="0" conaffinity="0" group="1" mass="0"/>
      </default>
      <!-- A foot: the only geom that collides, and only with the floor. Its priority
           makes its friction and solver values the contact's, whatever the floor's. -->
      <default class="foot">
        <geom type="sphere" size="0.000005" contype="0" conaffinity="1" condim="3"
              priority="1" friction="2 0 0" solref="0.001 1" solimp="0.1 0.95 0.00001 0.5 2"
              group="3" mass="0"/>
      </default>
      <!-- A visible ball at each tip, for rendering only. -->
      <default class="tip">
        <geom type="sphere" size="0.012" contype="0" conaffinity="0" group="1" mass="0"/>
      </default>
      <default class="attach">
        <site type="sphere" size="0.006" group="2" rgba="0.9 0.6 0.1 1"/>
      </default>
      <default class="foot_site">
        <site type="sphere" size="0.004" group="2" rgba="0.1 0.1 0.1 1"/>
      </default>
      <!-- k = 200 N/m, c = 10 N s/m, L0 = 0.1 m. -->
      <default class="spring">
        <tendon stiffness="200" damping="10" springlength="0.1" width="0.003"
                rgba="0.2 0.6 0.3 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Frame 1 = limbs 1 and 3. Limb 1: mass m = 1 kg, inertia m a^2 = 0.0225 kg m^2. -->
    <body name="limb1" childclass="walker" pos="0 0 0.3">
      <joint name="x1" type="slide" axis="1 0 0"/>
      <joint name="z1" type="slide" axis="0 0 1" ref="0.3"/>
      <joint name="th1" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.0225 0.0225 0.0225"/>
      <geom name="bar1" class="limb" rgba="0.15 0.35 0.75 1"/>
      <geom name="foot_1A" class="foot" pos="0 0 -0.3"/>
      <geom name="foot_1B" class="foot" pos="0 0 0.3"/>
      <geom name="tip_1A" class="tip" pos="0 0 -0.3" rgba="0.15 0.35 0.75 1"/>
      <geom name="tip_1B" class="tip" pos="0 0 0.3" rgba="0.15 0.35 0.75 1"/>
      <site name="foot_1A" class="foot_site" pos="0 0 -0.3"/>
      <site name="foot_1B" class="foot_site" pos="0 0 0.3"/>
      <site name="att_1A" class="attach" pos="0 0 -0.25"/>
      <site name="att_1B" class="attach" pos="0 0 0.25"/>
      <body name="limb3" euler="0 -90 0">
        <joint name="th3" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.0225 0.0225 0.0225"/>
        <geom name="bar3" class="limb" rgba="0.15 0.35 0.75 1"/>
        <geom name="foot_3A" class="foot" pos="0 0 -0.3"/>
        <geom name="foot_3B" class="foot" pos="0 0 0.3"/>
        <geom name="tip_3A" class="tip" pos="0 0 -0.3" rgba="0.15 0.35 0.75 1"/>
        <geom name="tip_3B" class="tip" pos="0 0 0.3" rgba="0.15 0.35 0.75 1"/>
        <site name="foot_3A" class="foot_site" pos="0 0 -0.3"/>
        <site name="foot_3B" class="foot_site" pos="0 0 0.3"/>
        <site name="att_3A" class="attach" pos="0 0 -0.25"/>
        <site name="att_3B" class="attach" pos="0 0 0.25"/>
      </body>
      <!-- The upper body: L5 = 0.3 m, m5 = 1 kg, I5 = 0.0225 kg m^2 about its COM at d5. -->
      <body name="torso">
        <joint name="th5" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.3" mass="1" diaginertia="0.0225 0.0225 0.0225"/>
        <geom name="torso" class="limb" fromto="0 0 0 0 0 0.3" size="0.012"
              rgba="0.45 0.25 0.60 1"/>
        <site name="torso_com" class="attach" pos="0 0 0.3"/>
      </body>
    </body>

    <!-- Frame 2 = limbs 2 and 4, not joined to frame 1: only the springs couple them.
         Limb 2 is turned by -45 degrees (theta2 = theta1 - pi/4), so its slides, world x
         and world z, read (1 0 -1) and (1 0 1) in its own frame. -->
    <body name="limb2" childclass="walker" pos="0 0 0.3" euler="0 -45 0">
      <joint name="x2" type="slide" axis="1 0 -1"/>
      <joint name="z2" type="slide" axis="1 0 1" ref="0.3"/>
      <joint name="th2" type="hinge" axis="0 1 0" ref="-45"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.0225 0.0225 0.0225"/>
      <geom name="bar2" class="limb" rgba="0.80 0.30 0.15 1"/>
      <geom name="foot_2A" class="foot" pos="0 0 -0.3"/>
      <geom name="foot_2B" class="foot" pos="0 0 0.3"/>
      <geom name="tip_2A" class="tip" pos="0 0 -0.3" rgba="0.80 0.30 0.15 1"/>
      <geom name="tip_2B" class="tip" pos="0 0 0.3" rgba="0.80 0.30 0.15 1"/>
      <site name="foot_2A" class="foot_site" pos="0 0 -0.3"/>
      <site name="foot_2B" class="foot_site" pos="0 0 0.3"/>
      <site name="att_2A" class="attach" pos="0 0 -0.25"/>
      <site name="att_2B" class="attach" pos="0 0 0.25"/>
      <body name="limb4" euler="0 -90 0">
        <joint name="th4" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.0225 0.0225 0.0225"/>
        <geom name="bar4" class="limb" rgba="0.80 0.30 0.15 1"/>
        <geom name="foot_4A" class="foot" pos="0 0 -0.3"/>
        <geom name="foot_4B" class="foot" pos="0 0 0.3"/>
        <geom name="tip_4A" class="tip" pos="0 0 -0.3" rgba="0.80 0.30 0.15 1"/>
        <geom name="tip_4B" class="tip" pos="0 0 0.3" rgba="0.80 0.30 0.15 1"/>
        <site name="foot_4A" class="foot_site" pos="0 0 -0.3"/>
        <site name="foot_4B" class="foot_site" pos="0 0 0.3"/>
        <site name="att_4A" class="attach" pos="0 0 -0.25"/>
        <site name="att_4B" class="attach" pos="0 0 0.25"/>
      </body>
    </body>
  </worldbody>

  <!-- The octagon of docs/model.md: neighbours in the ring 1A 2A 3A 4A 1B 2B 3B 4B. -->
  <tendon>
    <spatial name="spring_1A-2A" class="spring"><site site="att_1A"/><site site="att_2A"/></spatial>
    <spatial name="spring_2A-3A" class="spring"><site site="att_2A"/><site site="att_3A"/></spatial>
    <spatial name="spring_3A-4A" class="spring"><site site="att_3A"/><site site="att_4A"/></spatial>
    <spatial name="spring_4A-1B" class="spring"><site site="att_4A"/><site site="att_1B"/></spatial>
    <spatial name="spring_1B-2B" class="spring"><site site="att_1B"/><site site="att_2B"/></spatial>
    <spatial name="spring_2B-3B" class="spring"><site site="att_2B"/><site site="att_3B"/></spatial>
    <spatial name="spring_3B-4B" class="spring"><site site="att_3B"/><site site="att_4B"/></spatial>
    <spatial name="spring_4B-1A" class="spring"><site site="att_4B"/><site site="att_1A"/></spatial>
  </tendon>

  <!-- The hip motor between limb 1 and the upper body (gear -1: +u on limb 1), u in N m. -->
  <actuator>
    <motor name="hip" joint="th5" gear="-1" ctrlrange="-10 10"/>
  </actuator>

  <!-- The default start (docs/model.md): the nominal shape on foot 1A at x = 0 with
       theta1 = 0, the whole wheel turning rigidly about that foot at omega0 = 1.5 rad/s
       (clockwise: forward). qpos and qvel in joint order. -->
  <keyframe>
    <key name="start" qpos="0 0.3 0 0 0  0 0.3 -0.785398163397 0"
         qvel="0.45 0 1.5 0 0  0.45 0 1.5 0" ctrl="0"/>
  </keyframe>

  <!-- Floor force on each foot (found flag, then the net force in world coordinates),
       each tip's position, and the length and rate of each spring. -->
  <sensor>
    <contact name="contact_1A" geom1="foot_1A" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="contact_2A" geom1="foot_2A" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="contact_3A" geom1="foot_3A" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="contact_4A" geom1="foot_4A" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="contact_1B" geom1="foot_1B" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="contact_2B" geom1="foot_2B" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="contact_3B" geom1="foot_3B" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="contact_4B" geom1="foot_4B" geom2="floor" data="found force" reduce="netforce"/>
    <framepos name="tip_1A" objtype="site" objname="foot_1A"/>
    <framepos name="tip_2A" objtype="site" objname="foot_2A"/>
    <framepos name="tip_3A" objtype="site" objname="foot_3A"/>
    <framepos name="tip_4A" objtype="site" objname="foot_4A"/>
    <framepos name="tip_1B" objtype="site" objname="foot_1B"/>
    <framepos name="tip_2B" objtype="site" objname="foot_2B"/>
    <framepos name="tip_3B" objtype="site" objname="foot_3B"/>
    <framepos name="tip_4B" objtype="site" objname="foot_4B"/>
    <tendonpos name="length_1A-2A" tendon="spring_1A-2A"/>
    <tendonpos name="length_2A-3A" tendon="spring_2A-3A"/>
    <tendonpos name="length_3A-4A" tendon="spring_3A-4A"/>
    <tendonpos name="length_4A-1B" tendon="spring_4A-1B"/>
    <tendonpos name="length_1B-2B" tendon="spring_1B-2B"/>
    <tendonpos name="length_2B-3B" tendon="spring_2B-3B"/>
    <tendonpos name="length_3B-4B" tendon="spring_3B-4B"/>
    <tendonpos name="length_4B-1A" tendon="spring_4B-1A"/>
    <tendonvel name="rate_1A-2A" tendon="spring_1A-2A"/>
    <tendonvel name="rate_2A-3A" tendon="spring_2A-3A"/>
    <tendonvel name="rate_3A-4A" tendon="spring_3A-4A"/>
    <tendonvel name="rate_4A-1B" tendon="spring_4A-1B"/>
    <tendonvel name="rate_1B-2B" tendon="spring_1B-2B"/>
    <tendonvel name="rate_2B-3B" tendon="spring_2B-3B"/>
    <tendonvel name="rate_3B-4B" tendon="spring_3B-4B"/>
    <tendonvel name="rate_4B-1A" tendon="spring_4B-1A"/>
  </sensor>
</mujoco>
