<!-- Shared scene of the VCRW walkers: the floor, a sky, a light and a tracking camera.

     The world frame is the slope's frame: x points down the slope, z is normal to it and
     a tip touches the floor at z = 0. The slope itself is the tilt of gravity, written in
     each walker's <option> (and rewritten from Params by vcrw_mj.engine.model.build). The
     floor is the only geom the feet can touch: it has contype 1, the feet have
     conaffinity 1, nothing else collides. The floor plane sits one foot radius (5 um,
     vcrw_mj.engine.contact.DEFAULT.foot_radius) below z = 0, so that a tip at z = 0
     just touches it. The feet carry the contact values (priority 1): the floor's solref,
     solimp and friction below are the same numbers, for readers, and are not used. -->
<mujoco>
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <rgba haze="0.78 0.85 0.93 1"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <!-- A sky gradient (pale blue at the horizon, blue above), so no view shows black;
         bluer than the grey floor everywhere, so a picture tells the two apart. -->
    <texture name="sky" type="skybox" builtin="gradient" width="512" height="3072"
             rgb1="0.42 0.62 0.86" rgb2="0.66 0.78 0.92"/>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.82 0.84 0.86" rgb2="0.70 0.72 0.75"/>
    <material name="floor" texture="grid" texrepeat="4 4" texuniform="true" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -2 4" dir="0 0.45 -0.9" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.000005" material="floor"
          contype="1" conaffinity="0" condim="3" friction="2 0 0"
          solref="0.002 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <!-- Follows the walker's centre of mass from the side (looking along +y). -->
    <camera name="track" mode="trackcom" pos="0 -2.2 0.35" xyaxes="1 0 0 0 0 1"/>
  </worldbody>
</mujoco>
