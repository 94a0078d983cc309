<?xml version="1.0" encoding="UTF-8"?>
<!-- Behavior trees of the electromechanical actions (thesis Table 5.2), one per PDDL action,
     each with the action's name as its ID. The executor binds the action's arguments to the
     blackboard as arg0..argN (PlanSys2's convention); skills are in _skills.py (Table 5.1).
     Sequence/Fallback are BehaviorTree.CPP's memory versions. -->
<root BTCPP_format="4">
  <!-- Init: (?r) -->
  <BehaviorTree ID="init_robot">
    <Sequence>
      <JointMove robot="{arg0}" configuration="home"/>
      <ZeroForceTorque robot="{arg0}"/>
    </Sequence>
  </BehaviorTree>

  <!-- Attach End Effector: (?r ?t ?k), section 5.3.1's example: move to the rack, zero the
       F/T sensor, open the changer, insert into the tool, lock, pull out along a trajectory. -->
  <BehaviorTree ID="attach_end_effector">
    <Sequence>
      <CartesianMove target="{arg2}" offset="{arg1}"/>
      <ZeroForceTorque robot="{arg0}"/>
      <ToolChanger robot="{arg0}" state="open"/>
      <RetryUntilSuccessful num_attempts="2">
        <Fallback>
          <Insert object="{arg0}" target="{arg1}"/>
          <Sequence>
            <CartesianMove target="{arg2}" offset="{arg1}"/>
            <AlwaysFailure/>
          </Sequence>
        </Fallback>
      </RetryUntilSuccessful>
      <ToolChanger robot="{arg0}" state="lock"/>
      <ReplayMove reference="{arg2}" trajectory="tool_exit"/>
    </Sequence>
  </BehaviorTree>

  <!-- Detach End Effector: (?r ?t ?k) -->
  <BehaviorTree ID="detach_end_effector">
    <Sequence>
      <ReplayMove reference="{arg2}" trajectory="tool_enter"/>
      <ToolChanger robot="{arg0}" state="open"/>
      <CartesianMove target="{arg2}" offset="clear"/>
    </Sequence>
  </BehaviorTree>

  <!-- Unfasten: (?r ?d ?m ?l), every nut at the location (DriveNuts: NutDriver per stud). -->
  <BehaviorTree ID="unfasten">
    <Sequence>
      <VisualServo target="{arg2}"/>
      <RetryUntilSuccessful num_attempts="2">
        <DriveNuts location="{arg3}" direction="ccw"/>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>

  <!-- Fasten: (?r ?d ?m ?l) -->
  <BehaviorTree ID="fasten">
    <Sequence>
      <VisualServo target="{arg2}"/>
      <RetryUntilSuccessful num_attempts="2">
        <DriveNuts location="{arg3}" direction="cw"/>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>

  <!-- Pick: (?r ?g ?o ?l) -->
  <BehaviorTree ID="pick">
    <Sequence>
      <GripperCommand gripper="{arg1}" command="open"/>
      <KeypointGrasp object="{arg2}"/>
      <RetryUntilSuccessful num_attempts="2">
        <Sequence>
          <CartesianMove target="{arg2}" offset="grasp"/>
          <GripperCommand gripper="{arg1}" command="close"/>
        </Sequence>
      </RetryUntilSuccessful>
      <CartesianMove target="{arg3}" offset="lift"/>
    </Sequence>
  </BehaviorTree>

  <!-- Place: (?r ?g ?o ?l) -->
  <BehaviorTree ID="place">
    <Sequence>
      <CartesianMove target="{arg3}" offset="approach"/>
      <CompliantMove target="{arg3}"/>
      <GripperCommand gripper="{arg1}" command="open"/>
      <AddFrame frame="{arg2}" parent="{arg3}"/>
      <CartesianMove target="{arg3}" offset="lift"/>
    </Sequence>
  </BehaviorTree>

  <!-- Detect Keypoints: (?r ?o) -->
  <BehaviorTree ID="detect_keypoints">
    <Sequence>
      <CartesianMove target="{arg1}" offset="view"/>
      <DetectKeypoints object="{arg1}"/>
    </Sequence>
  </BehaviorTree>

  <!-- Unplug Object: (?r ?g ?c ?p) -->
  <BehaviorTree ID="unplug">
    <Sequence>
      <KeypointGrasp object="{arg2}"/>
      <GripperCommand gripper="{arg1}" command="close"/>
      <ZeroForceTorque robot="{arg0}"/>
      <RetryUntilSuccessful num_attempts="2">
        <Unplug object="{arg2}" target="{arg3}"/>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>

  <!-- Insert Object: (?r ?g ?c ?p ?m ?l); the Insert skill runs meet/search/embed/lock. -->
  <BehaviorTree ID="insert">
    <Sequence>
      <KeypointMove object="{arg2}" target="{arg3}"/>
      <ZeroForceTorque robot="{arg0}"/>
      <Fallback>
        <Insert object="{arg2}" target="{arg3}"/>
        <Sequence>
          <VisualServo target="{arg3}"/>
          <Insert object="{arg2}" target="{arg3}"/>
        </Sequence>
      </Fallback>
      <GripperCommand gripper="{arg1}" command="open"/>
    </Sequence>
  </BehaviorTree>
</root>
