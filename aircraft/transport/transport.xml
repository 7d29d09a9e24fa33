<?xml version="1.0"?>
<!--
  Six-DOF transport for the impaired-aircraft testbed: a 737-class twin whose aerodynamics
  come from Python. The <aerodynamics> section is six body-axis loads read from properties
  (ext/aero/*, lbf and ft*lbf about AERORP) that the testbed sets every step from the full
  vortex lattice of transport-vlm.toml (same structural frame: x aft, y right, z up, origin at
  the wing root leading edge) plus its profile/fuselage model. No network <input> elements.
  Surfaces: the FCS actuators turn fcs/*-cmd-rad (set by the Python inner loop) into
  fcs/*-pos-rad (first-order lag 25 1/s, 40 deg/s rate limit, travel limits); the lattice
  reads the positions. Mass 45,941 kg (101,282 lb) with the fuel frozen, inertias of the
  JSBSim 737 model, CG at x = 5.0 m (about 25 % static margin with the fuselage model).
-->
<fdm_config name="transport" version="2.0" release="BETA"
    xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">
  <fileheader>
    <author> impaired-aircraft testbed </author>
    <description> 737-class transport with Python-computed (vortex-lattice) loads </description>
  </fileheader>
  <metrics>
    <wingarea unit="M2"> 108.8 </wingarea>
    <wingspan unit="M"> 28.88 </wingspan>
    <chord unit="M"> 4.131562 </chord>
    <htailarea unit="M2"> 32.5 </htailarea>
    <htailarm unit="M"> 14.5 </htailarm>
    <vtailarea unit="M2"> 26.25 </vtailarea>
    <vtailarm unit="M"> 13.5 </vtailarm>
    <location name="AERORP" unit="M"> <x> 4.2115 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> -15 </x> <y> 0 </y> <z> 1 </z> </location>
    <location name="VRP" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>
  <mass_balance negated_crossproduct_inertia="true">
    <ixx unit="SLUG*FT2"> 562000 </ixx>
    <iyy unit="SLUG*FT2"> 1.473e+06 </iyy>
    <izz unit="SLUG*FT2"> 1.894e+06 </izz>
    <ixy unit="SLUG*FT2"> 0 </ixy>
    <ixz unit="SLUG*FT2"> 8000 </ixz>
    <iyz unit="SLUG*FT2"> 0 </iyz>
    <emptywt unit="LBS"> 95282.0 </emptywt>
    <location name="CG" unit="M"> <x> 5.0 </x> <y> 0 </y> <z> -0.5 </z> </location>
    <!-- pointmass 0: the lost part of a damaged wing, as a negative mass the testbed sets
         at the damage (testbed/sixdof.py, [sixdof] mass_loss); zero until then -->
    <pointmass name="lost wing part">
      <weight unit="LBS"> 0.0 </weight>
      <location unit="M"> <x> 5.0 </x> <y> 0 </y> <z> -0.5 </z> </location>
    </pointmass>
  </mass_balance>
  <ground_reactions>
    <contact name="Nose Gear" type="BOGEY">
      <location unit="M"> <x> -12.0 </x> <y> 0.0 </y> <z> -3.0 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 90000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 4000 </damping_coeff>
      <max_steer unit="DEG"> 35 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable> 1 </retractable>
    </contact>
    <contact name="Left Main Gear" type="BOGEY">
      <location unit="M"> <x> 5.8 </x> <y> -2.9 </y> <z> -3.0 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 120000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 10000 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable> 1 </retractable>
    </contact>
    <contact name="Right Main Gear" type="BOGEY">
      <location unit="M"> <x> 5.8 </x> <y> 2.9 </y> <z> -3.0 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 120000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 10000 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable> 1 </retractable>
    </contact>
  </ground_reactions>
  <propulsion>
    <engine file="CFM56">
      <feed> 0 </feed>
      <thruster file="direct">
        <location unit="M"> <x> -2.0 </x> <y> -4.9 </y> <z> -1.2 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
      </thruster>
    </engine>
    <engine file="CFM56">
      <feed> 1 </feed>
      <thruster file="direct">
        <location unit="M"> <x> -2.0 </x> <y> 4.9 </y> <z> -1.2 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
      </thruster>
    </engine>
    <tank type="FUEL">
      <location unit="M"> <x> 5.0 </x> <y> -3.0 </y> <z> -0.5 </z> </location>
      <capacity unit="LBS"> 12000 </capacity>
      <contents unit="LBS"> 3000 </contents>
    </tank>
    <tank type="FUEL">
      <location unit="M"> <x> 5.0 </x> <y> 3.0 </y> <z> -0.5 </z> </location>
      <capacity unit="LBS"> 12000 </capacity>
      <contents unit="LBS"> 3000 </contents>
    </tank>
  </propulsion>
  <flight_control name="FCS">
    <property value="0">fcs/elevator-cmd-rad</property>
    <property value="0">fcs/aileron-cmd-rad</property>
    <property value="0">fcs/rudder-cmd-rad</property>
    <channel name="elevator">
      <actuator name="fcs/elevator-actuator">
        <input> fcs/elevator-cmd-rad </input>
        <lag> 25.0 </lag>
        <rate_limit> 0.7 </rate_limit>
        <clipto> <min> -0.44 </min> <max> 0.44 </max> </clipto>
        <output> fcs/elevator-pos-rad </output>
      </actuator>
    </channel>
    <channel name="aileron">
      <actuator name="fcs/aileron-actuator">
        <input> fcs/aileron-cmd-rad </input>
        <lag> 25.0 </lag>
        <rate_limit> 0.7 </rate_limit>
        <clipto> <min> -0.35 </min> <max> 0.35 </max> </clipto>
        <output> fcs/aileron-pos-rad </output>
      </actuator>
    </channel>
    <channel name="rudder">
      <actuator name="fcs/rudder-actuator">
        <input> fcs/rudder-cmd-rad </input>
        <lag> 25.0 </lag>
        <rate_limit> 0.7 </rate_limit>
        <clipto> <min> -0.44 </min> <max> 0.44 </max> </clipto>
        <output> fcs/rudder-pos-rad </output>
      </actuator>
    </channel>
  </flight_control>
  <aerodynamics>
    <property value="0">ext/aero/fx-lbs</property>
    <property value="0">ext/aero/fy-lbs</property>
    <property value="0">ext/aero/fz-lbs</property>
    <property value="0">ext/aero/l-ftlbs</property>
    <property value="0">ext/aero/m-ftlbs</property>
    <property value="0">ext/aero/n-ftlbs</property>
    <axis name="X">
      <function name="aero/ext/x"> <property> ext/aero/fx-lbs </property> </function>
    </axis>
    <axis name="Y">
      <function name="aero/ext/y"> <property> ext/aero/fy-lbs </property> </function>
    </axis>
    <axis name="Z">
      <function name="aero/ext/z"> <property> ext/aero/fz-lbs </property> </function>
    </axis>
    <axis name="ROLL">
      <function name="aero/ext/roll"> <property> ext/aero/l-ftlbs </property> </function>
    </axis>
    <axis name="PITCH">
      <function name="aero/ext/pitch"> <property> ext/aero/m-ftlbs </property> </function>
    </axis>
    <axis name="YAW">
      <function name="aero/ext/yaw"> <property> ext/aero/n-ftlbs </property> </function>
    </axis>
  </aerodynamics>
</fdm_config>
