<?xml version="1.0" encoding="UTF-8"?>
<!--
  The "Z" (lawnmower) search baseline of paper §5.1: the coop_search manual
  tree with the cooperative search replaced by ZSearch, so the two are
  compared at equal time, speed and swath. It knows no other task, so on the
  other scenarios it measures what plain searching achieves there.

  Safety first, then the mission: steer around an obstacle ahead; open the
  distance from a threat that comes close; otherwise, inside the security
  domain, mow its own strip with the lawnmower ("Z") pattern; outside
  it, head home while the way ahead is clear, else stop.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="LawnmowerSearch">
            <Sequence name="AvoidCollision">
                <ObstacleAhead range="50.0" half_angle="0.6"/>
                <AvoidObstacle speed="1.5" turn_angle="0.6" clearance="50.0"/>
            </Sequence>
            <Sequence name="EvadeThreat">
                <ThreatInRange range="45.0"/>
                <EvadeThreat speed="2.5" clearance="90.0"/>
            </Sequence>
            <ReactiveSequence name="MowInSafeDomain">
                <InSafeDomain boundary_margin="10.0" clearance="10.0"/>
                <ZSearch speed="2.0" lane_spacing="100.0"/>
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
