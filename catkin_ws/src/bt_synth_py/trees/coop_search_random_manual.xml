<?xml version="1.0" encoding="UTF-8"?>
<!--
  Hand-designed red tree for the coop_search_random scenario: the yardstick
  of the normalised income there.

  Safety first, then the mission: steer around an obstacle ahead; open the
  distance from a threat that comes close; otherwise, inside the security
  domain, search cooperatively: the team's uncovered area is split into
  balanced shares (PartitionSearch) and each vehicle sweeps its own; outside
  it, head home while the way ahead is clear, else stop.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="CooperativeSearch">
            <Sequence name="AvoidCollision">
                <ObstacleAhead range="50.0" half_angle="0.6"/>
                <AvoidObstacle speed="1.5" turn_angle="0.6" clearance="50.0"/>
            </Sequence>
            <Sequence name="EvadeThreat">
                <ThreatInRange range="45.0"/>
                <EvadeThreat speed="2.5" clearance="90.0"/>
            </Sequence>
            <ReactiveSequence name="SearchInSafeDomain">
                <InSafeDomain boundary_margin="10.0" clearance="10.0"/>
                <PartitionSearch speed="2.0" replan_period="30.0" strip_bias="2.0"/>
            </ReactiveSequence>
            <ReactiveSequence name="ReturnWhileClear">
                <Inverter>
                    <ObstacleAhead range="50.0" half_angle="0.6"/>
                </Inverter>
                <ReturnHome speed="1.5" acceptance_radius="10.0"/>
            </ReactiveSequence>
            <Hold/>
        </ReactiveFallback>
    </BehaviorTree>
</root>
