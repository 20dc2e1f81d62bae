<!-- Shared scene of the VCRW walkers: the floor, a light and a tracking camera.

     The world frame is the slope's frame: x points down the slope, z is normal to it and
     the floor is the plane z = 0. The slope itself is the tilt of gravity, set from Python
     (vcrw_mj.engine.model.build) from the parameters slope and g. The floor is the only geom the
     feet can touch: it has contype 1, the feet have conaffinity 1, nothing else collides. -->
<mujoco>
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.82 0.84 0.86" rgb2="0.70 0.72 0.75"/>
    <material name="floor" texture="grid" texrepeat="4 4" texuniform="true" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -2 4" dir="0 0.45 -0.9" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor"
          contype="1" conaffinity="0" condim="3" friction="2 0 0"
          solref="0.002 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <!-- Follows the walker's centre of mass from the side (looking along +y). -->
    <camera name="track" mode="trackcom" pos="0 -2.2 0.35" xyaxes="1 0 0 0 0 1"/>
  </worldbody>
</mujoco>
