<?xml version="1.0" encoding="UTF-8"?>
<!-- Behavior trees of the electromechanical actions (thesis Table 5.2) on the physical world:
     one per PDDL action of planning/electromechanical.pddl, its ID the action's name, the
     arguments bound as arg0..argN (knowledge-base names; _assembly.AssemblyBinding maps them
     onto the scene). Leaves are the skills of manipulation (Table 5.1) and the task leaves of
     _assembly.py. Sequence/Fallback are BehaviorTree.CPP's memory versions. Recoveries in the
     trees: a tool that does not seat re-locates the rack from its fiducial and tries again; a
     nut drive that fails (a dropped nut) runs again and fetches the loose nut; an insertion
     that fails re-grasps the plug if it slid in the fingers (back into its storage port and out
     again), re-perceives the port and inserts again. -->
<root BTCPP_format="4">
  <!-- Init: (?r) -->
  <BehaviorTree ID="init_robot">
    <Sequence>
      <JointMove robot="{arg0}" configuration="home"/>
      <ZeroForceTorque robot="{arg0}"/>
    </Sequence>
  </BehaviorTree>

  <!-- Attach End Effector: (?r ?t ?k) -->
  <BehaviorTree ID="attach_end_effector">
    <Sequence>
      <JointMove robot="{arg0}" configuration="home"/>
      <RetryUntilSuccessful num_attempts="2">
        <Fallback>
          <AttachTool tool="{arg1}" rack="{arg2}"/>
          <ForceFailure>
            <LocateRack rack="{arg2}"/>
          </ForceFailure>
        </Fallback>
      </RetryUntilSuccessful>
      <ZeroForceTorque robot="{arg0}"/>
    </Sequence>
  </BehaviorTree>

  <!-- Detach End Effector: (?r ?t ?k) -->
  <BehaviorTree ID="detach_end_effector">
    <Sequence>
      <JointMove robot="{arg0}" configuration="home"/>
      <DetachTool tool="{arg1}" rack="{arg2}"/>
    </Sequence>
  </BehaviorTree>

  <!-- Unfasten: (?r ?d ?m ?l), every nut at the location, nuts set down in the tray -->
  <BehaviorTree ID="unfasten">
    <RetryUntilSuccessful num_attempts="2">
      <DriveNuts location="{arg3}" direction="ccw"/>
    </RetryUntilSuccessful>
  </BehaviorTree>

  <!-- Fasten: (?r ?d ?m ?l), loose nuts fetched into the socket -->
  <BehaviorTree ID="fasten">
    <RetryUntilSuccessful num_attempts="3">
      <DriveNuts location="{arg3}" direction="cw"/>
    </RetryUntilSuccessful>
  </BehaviorTree>

  <!-- Pick: (?r ?g ?o ?l) -->
  <BehaviorTree ID="pick">
    <Sequence>
      <DetectObject object="{arg2}"/>
      <PickObject object="{arg2}"/>
    </Sequence>
  </BehaviorTree>

  <!-- Place: (?r ?g ?o ?l) -->
  <BehaviorTree ID="place">
    <PlaceObject object="{arg2}" location="{arg3}"/>
  </BehaviorTree>

  <!-- Detect Keypoints: (?r ?o) -->
  <BehaviorTree ID="detect_keypoints">
    <DetectObject object="{arg1}"/>
  </BehaviorTree>

  <!-- Unplug Object: (?r ?g ?c ?p) -->
  <BehaviorTree ID="unplug">
    <Sequence>
      <ZeroForceTorque robot="{arg0}"/>
      <RetryUntilSuccessful num_attempts="2">
        <UnplugConnector object="{arg2}" port="{arg3}"/>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>

  <!-- Insert Object: (?r ?g ?c ?p ?m ?l) -->
  <BehaviorTree ID="insert">
    <Sequence>
      <DetectObject object="{arg3}"/>
      <ZeroForceTorque robot="{arg0}"/>
      <Fallback>
        <InsertConnector object="{arg2}" port="{arg3}"/>
        <Sequence>
          <ReseatConnector object="{arg2}"/>
          <DetectObject object="{arg3}"/>
          <InsertConnector object="{arg2}" port="{arg3}"/>
        </Sequence>
      </Fallback>
    </Sequence>
  </BehaviorTree>
</root>
