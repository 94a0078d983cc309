<?xml version="1.0" encoding="UTF-8"?>
<!-- Predicates of the electromechanical assembly domain (thesis sections 5.3.2 and 5.6.1).
     planning/electromechanical.pddl declares the same predicates; load_domain checks it. -->
<knowledge_cell name="electromechanical_predicates">
  <predicates>
    <predicate name="uninitialized"><parameter name="r" type="robot"/></predicate>
    <predicate name="initialized"><parameter name="r" type="robot"/></predicate>
    <predicate name="hand_free"><parameter name="r" type="robot"/></predicate>
    <predicate name="attached">
      <parameter name="r" type="robot"/><parameter name="t" type="tool"/></predicate>
    <predicate name="tool_in_rack">
      <parameter name="t" type="tool"/><parameter name="k" type="tool_rack"/></predicate>
    <predicate name="gripper_type">
      <parameter name="g" type="gripper"/><parameter name="f" type="gripper_function"/></predicate>
    <predicate name="tool_empty"><parameter name="t" type="tool"/></predicate>
    <predicate name="holding">
      <parameter name="t" type="tool"/><parameter name="o" type="solid_object"/></predicate>
    <predicate name="located">
      <parameter name="o" type="solid_object"/><parameter name="l" type="location"/></predicate>
    <predicate name="location_free"><parameter name="l" type="location"/></predicate>
    <predicate name="fastened">
      <parameter name="m" type="module"/><parameter name="l" type="location"/></predicate>
    <predicate name="free"><parameter name="o" type="solid_object"/></predicate>
    <predicate name="install_site"><parameter name="l" type="location"/></predicate>
    <predicate name="plugged">
      <parameter name="c" type="electrical_connector"/><parameter name="p" type="port"/></predicate>
    <predicate name="port_free"><parameter name="p" type="port"/></predicate>
    <predicate name="port_of">
      <parameter name="p" type="port"/><parameter name="m" type="module"/></predicate>
    <predicate name="mates">
      <parameter name="c" type="electrical_connector"/><parameter name="p" type="port"/></predicate>
    <predicate name="keypoints_known"><parameter name="o" type="solid_object"/></predicate>
  </predicates>
</knowledge_cell>
