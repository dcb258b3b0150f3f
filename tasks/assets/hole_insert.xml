<!-- The planar 5-link arm (planar5.xml, included unchanged) and a slot ("hole") along +x at
     y = 0: two side walls from x = 0.55 to 0.90 and a back wall at x = 0.92, capsules of radius
     0.03 in the arm's plane. The slot is 0.11 m wide between wall surfaces; the links are
     0.04 m thick, so a link lying in the slot has 3.5 cm of play on either side. The walls are
     hole.xml's; used by the hole_insert task, whose arm starts at the slot's mouth, aligned with it.
     Contacts are on, but only for the explicit <pair>s below: links 4 and 5 (the two links that
     enter the slot) against the side walls, and link 5 against the back wall. Link 3 stays more
     than 10 cm from every wall on the way in and is left out. Every arm geom keeps
     contype = conaffinity = 0, so MJX sees exactly these 5 capsule-capsule pairs and no others.
     Frictionless (condim 1); solref 0.02 = 2 physics steps (the stiffest MuJoCo keeps stable at
     this timestep), solimp 0.95-0.99. Physics timestep 0.01 s (2 substeps per 0.02 s control
     step, as the other planar tasks); 2 solver iterations (1 is unstable when a link is pushed
     into a wall; 2 and 4 give the same penetrations to 1e-4 m). -->
<mujoco model="hole_insert">
  <include file="planar5.xml"/>
  <option timestep="0.01" iterations="2" ls_iterations="4">
    <flag contact="enable"/>
  </option>
  <worldbody>
    <geom name="wall_left" type="capsule" fromto="0.55 0.085 0 0.9 0.085 0" size="0.03" rgba="0.8 0.4 0.2 1"/>
    <geom name="wall_right" type="capsule" fromto="0.55 -0.085 0 0.9 -0.085 0" size="0.03" rgba="0.8 0.4 0.2 1"/>
    <geom name="wall_back" type="capsule" fromto="0.92 -0.085 0 0.92 0.085 0" size="0.03" rgba="0.8 0.4 0.2 1"/>
    <site name="goal" pos="0.82 0 0" rgba="0.2 0.9 0.2 1"/>
  </worldbody>
  <contact>
    <pair geom1="link4" geom2="wall_left" condim="1" solref="0.02 1" solimp="0.95 0.99 0.001"/>
    <pair geom1="link4" geom2="wall_right" condim="1" solref="0.02 1" solimp="0.95 0.99 0.001"/>
    <pair geom1="link5" geom2="wall_left" condim="1" solref="0.02 1" solimp="0.95 0.99 0.001"/>
    <pair geom1="link5" geom2="wall_right" condim="1" solref="0.02 1" solimp="0.95 0.99 0.001"/>
    <pair geom1="link5" geom2="wall_back" condim="1" solref="0.02 1" solimp="0.95 0.99 0.001"/>
  </contact>
</mujoco>
