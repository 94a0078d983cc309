<?xml version="1.0" encoding="UTF-8"?>
<!-- The thesis's Attach End Effector behavior (§5.3.1), written as Groot2 saves a
     BehaviorTree.CPP v4 project: several trees, explicit and compact node forms,
     SubTree remapping, _autoremap, a model list and descriptions. -->
<root BTCPP_format="4" main_tree_to_execute="AttachEndEffector">
  <BehaviorTree ID="AttachEndEffector" _description="insert the tool changer into a tool, lock, pull out">
    <Sequence name="attach">
      <SubTree ID="MoveToRack" rack="{tool_rack}" _autoremap="true"/>
      <Fallback name="insert_or_retry">
        <RetryUntilSuccessful num_attempts="3">
          <ReactiveSequence>
            <Condition ID="ForceBelow" wrench="{wrench}" limit="40.0"/>
            <Action ID="Insert" depth="0.015" speed="0.01"/>
          </ReactiveSequence>
        </RetryUntilSuccessful>
        <ForceFailure>
          <ZeroForceTorque/>
        </ForceFailure>
      </Fallback>
      <ToolChanger lock="true"/>
      <Parallel success_count="1">
        <Timeout msec="4000">
          <ReplayMove trajectory="pull_out" rack="{tool_rack}"/>
        </Timeout>
        <KeepRunningUntilFailure>
          <ForceBelow wrench="{wrench}" limit="80"/>
        </KeepRunningUntilFailure>
      </Parallel>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="MoveToRack">
    <ReactiveFallback>
      <AtPose pose="{rack}" tolerance="0.002"/>
      <Sequence>
        <CartesianMove goal="{rack}" speed="{speed}" _uid="7"/>
        <Inverter>
          <AtPose pose="{rack}" tolerance="0.5"/>
        </Inverter>
      </Sequence>
    </ReactiveFallback>
  </BehaviorTree>

  <TreeNodesModel>
    <Action ID="CartesianMove">
      <description>Inverse kinematic planning and tracking to a pose in SE(3)</description>
      <input_port name="goal" type="std::string">frame name in the knowledge base</input_port>
      <input_port name="speed" type="double" default="0.1"/>
    </Action>
    <Condition ID="AtPose">
      <input_port name="pose" type="std::string"/>
      <input_port name="tolerance" type="double"/>
    </Condition>
    <Condition ID="ForceBelow">
      <input_port name="wrench" type="double"/>
      <input_port name="limit" type="double"/>
    </Condition>
    <Action ID="Insert">
      <input_port name="depth" type="double"/>
      <input_port name="speed" type="double"/>
    </Action>
    <Action ID="ZeroForceTorque"/>
    <Action ID="ToolChanger">
      <input_port name="lock" type="bool"/>
    </Action>
    <Action ID="ReplayMove">
      <input_port name="trajectory" type="std::string"/>
      <input_port name="rack" type="std::string"/>
    </Action>
  </TreeNodesModel>
</root>
