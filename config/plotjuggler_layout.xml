<?xml version='1.0' encoding='UTF-8'?>
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="Motor and controller" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.250000;0.250000;0.250000;0.250000" count="4">
     <DockArea name="Motor position and reference [rad]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/clutch/joint_states/motor/position" color="#1f77b4"/>
       <curve name="/clutch/position_target/position" color="#d62728"/>
       <curve name="/clutch/controller_state/reference" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="Position error [rad] and sliding surface [rad/s]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/clutch/controller_state/error" color="#1f77b4"/>
       <curve name="/clutch/controller_state/sliding_surface" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="Armature voltage [V]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/clutch/motor_voltage/data" color="#1f77b4"/>
       <curve name="/clutch/controller_state/voltage" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="Motor current [A] (simulator) and k_t*i [N*m] (measured)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/clutch/actuator_state/motor_current" color="#1f77b4"/>
       <curve name="/clutch/joint_states/motor/effort" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="Clutch and drivetrain" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="Clutch torque [N*m]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/clutch/drivetrain_state/output_shaft/effort" color="#1f77b4"/>
       <curve name="/clutch/engagement_status/clutch_torque_estimate" color="#d62728"/>
       <curve name="/clutch/actuator_state/clutch_torque" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="Shaft speeds [rad/s]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/clutch/drivetrain_state/input_shaft/velocity" color="#1f77b4"/>
       <curve name="/clutch/drivetrain_state/output_shaft/velocity" color="#d62728"/>
       <curve name="/clutch/drivetrain_state/inertia_disk/velocity" color="#2ca02c"/>
       <curve name="/clutch/engagement_status/slip_speed" color="#ff7f0e"/>
      </plot>
     </DockArea>
     <DockArea name="Supervisor state (0 DISENGAGED, 1 APPROACH, 2 SLIPPING, 3 ENGAGED, 4 RELEASING, 5 HOLDING, 6 FAULT)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/clutch/engagement_status/state" color="#1f77b4"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <!-- - - - - - - - - - - - - - - -->
 <Plugins/>
 <customMathEquations/>
 <snippets/>
</root>
