<!-- rw8: the rigid eight-legged rimless wheel, VCRW1's two cross frames welded at the
     nominal shape (frame 2 at pi/4 from frame 1): one rigid body of mass 4 m and inertia
     4 m a^2 about its centre, eight spokes of length L, no spring acting.

     The same conventions as vcrw1.xml (read its header for the coordinates): the wheel is
     one body on planar root joints (slide x, slide z, hinge y) whose angle is theta1; limb
     i's bar, feet and sites lie along theta_i = theta1 - (i - 1) pi/4. The eight tendons
     of the other walkers' octagon are kept with stiffness and damping zero, undrawn: they
     cannot act in one rigid body, and they give rw8 the same sensors as the others.

     Standing alone: qpos0 is the wheel standing on foot 1A (centre at height L, theta1 =
     0) and each joint's ref is that pose. The keyframe "start" is the default start:
     `python -m mujoco.viewer --mjcf=models/rw8.xml`, then load key 0 and run.

     Values are Table I of Asano et al. (IROS 2022); every one of them is overwritten from
     Params by vcrw_mj.engine.model.build. -->
<mujoco model="rw8">
  <include file="scene.xml"/>

  <compiler angle="degree" autolimits="true"/>
  <!-- Slope phi = 0.1 rad: gravity (g sin phi, 0, -g cos phi), g = 9.81 m/s^2.
       Contact and solver settings: the default, vcrw_mj.engine.contact.DEFAULT, at its
       finest step. The engine steps event-aware (0.25 ms at contact events, up to 2 ms
       between them, docs/contact_settings.md), which a file cannot say: a plain
       mj_step loop on this file steps uniformly at 0.25 ms. -->
  <option timestep="0.00025" gravity="0.979365817305 0 -9.760990861377" cone="elliptic"
          integrator="RK4" iterations="100" tolerance="1e-10"/>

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
              priority="1" friction="2 0 0" solref="0.0005 2" solimp="0.9 0.95 0.001 0.5 2"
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
      <!-- rw8 has no spring-dampers: stiffness and damping zero, not drawn. -->
      <default class="spring">
        <tendon stiffness="0" damping="0" springlength="0.1" width="0.003"
                rgba="0.2 0.6 0.3 0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- The wheel: mass 4 m = 4 kg, inertia 4 m a^2 = 0.09 kg m^2 about its centre. -->
    <body name="wheel" childclass="walker" pos="0 0 0.3">
      <joint name="x1" type="slide" axis="1 0 0"/>
      <joint name="z1" type="slide" axis="0 0 1" ref="0.3"/>
      <joint name="th1" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="4" diaginertia="0.09 0.09 0.09"/>
      <!-- Limb 1: theta1 = theta1. -->
      <geom name="bar1" class="limb" fromto="0 0 -0.3 0 0 0.3"
            rgba="0.15 0.35 0.75 1"/>
      <geom name="foot_1A" class="foot" pos="0 0 -0.3"/>
      <geom name="foot_1B" class="foot" pos="0 0 0.3"/>
      <geom name="tip_1A" class="tip" pos="0 0 -0.3" rgba="0.15 0.35 0.75 1"/>
      <geom name="tip_1B" class="tip" pos="0 0 0.3" rgba="0.15 0.35 0.75 1"/>
      <site name="foot_1A" class="foot_site" pos="0 0 -0.3"/>
      <site name="foot_1B" class="foot_site" pos="0 0 0.3"/>
      <site name="att_1A" class="attach" pos="0 0 -0.25"/>
      <site name="att_1B" class="attach" pos="0 0 0.25"/>
      <!-- Limb 2: theta2 = theta1 - 45 deg. -->
      <geom name="bar2" class="limb" fromto="0.212132034356 0 -0.212132034356 -0.212132034356 0 0.212132034356"
            rgba="0.80 0.30 0.15 1"/>
      <geom name="foot_2A" class="foot" pos="0.212132034356 0 -0.212132034356"/>
      <geom name="foot_2B" class="foot" pos="-0.212132034356 0 0.212132034356"/>
      <geom name="tip_2A" class="tip" pos="0.212132034356 0 -0.212132034356" rgba="0.80 0.30 0.15 1"/>
      <geom name="tip_2B" class="tip" pos="-0.212132034356 0 0.212132034356" rgba="0.80 0.30 0.15 1"/>
      <site name="foot_2A" class="foot_site" pos="0.212132034356 0 -0.212132034356"/>
      <site name="foot_2B" class="foot_site" pos="-0.212132034356 0 0.212132034356"/>
      <site name="att_2A" class="attach" pos="0.176776695297 0 -0.176776695297"/>
      <site name="att_2B" class="attach" pos="-0.176776695297 0 0.176776695297"/>
      <!-- Limb 3: theta3 = theta1 - 90 deg. -->
      <geom name="bar3" class="limb" fromto="0.3 0 0 -0.3 0 0"
            rgba="0.15 0.35 0.75 1"/>
      <geom name="foot_3A" class="foot" pos="0.3 0 0"/>
      <geom name="foot_3B" class="foot" pos="-0.3 0 0"/>
      <geom name="tip_3A" class="tip" pos="0.3 0 0" rgba="0.15 0.35 0.75 1"/>
      <geom name="tip_3B" class="tip" pos="-0.3 0 0" rgba="0.15 0.35 0.75 1"/>
      <site name="foot_3A" class="foot_site" pos="0.3 0 0"/>
      <site name="foot_3B" class="foot_site" pos="-0.3 0 0"/>
      <site name="att_3A" class="attach" pos="0.25 0 0"/>
      <site name="att_3B" class="attach" pos="-0.25 0 0"/>
      <!-- Limb 4: theta4 = theta1 - 135 deg. -->
      <geom name="bar4" class="limb" fromto="0.212132034356 0 0.212132034356 -0.212132034356 0 -0.212132034356"
            rgba="0.80 0.30 0.15 1"/>
      <geom name="foot_4A" class="foot" pos="0.212132034356 0 0.212132034356"/>
      <geom name="foot_4B" class="foot" pos="-0.212132034356 0 -0.212132034356"/>
      <geom name="tip_4A" class="tip" pos="0.212132034356 0 0.212132034356" rgba="0.80 0.30 0.15 1"/>
      <geom name="tip_4B" class="tip" pos="-0.212132034356 0 -0.212132034356" rgba="0.80 0.30 0.15 1"/>
      <site name="foot_4A" class="foot_site" pos="0.212132034356 0 0.212132034356"/>
      <site name="foot_4B" class="foot_site" pos="-0.212132034356 0 -0.212132034356"/>
      <site name="att_4A" class="attach" pos="0.176776695297 0 0.176776695297"/>
      <site name="att_4B" class="attach" pos="-0.176776695297 0 -0.176776695297"/>
    </body>
  </worldbody>

  <!-- The octagon of the other walkers (inactive here): neighbours in the ring. -->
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

  <!-- The default start (docs/model.md): the wheel on foot 1A at x = 0 with
       theta1 = 0, turning about that foot at omega0 = 1.5 rad/s (clockwise: down the
       slope). qpos and qvel in joint order (x1 z1 th1). -->
  <keyframe>
    <key name="start" qpos="0 0.3 0" qvel="0.45 0 1.5"/>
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
