<?xml version="1.0" encoding="UTF-8"?>
<!--
  Blue's hand-designed tree in the adversarial scenario: steer around an
  obstacle ahead; strike an enemy in strike range while strikes are left;
  pursue an enemy in sonar range while strikes are left, as fast as red can
  evade; otherwise, inside the security domain, converge on red's staging
  area in the west at full speed; outside the domain, head home while the
  way is clear, else stop.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="Defend">
            <Sequence name="AvoidCollision">
                <ObstacleAhead range="40.0" half_angle="0.6"/>
                <AvoidObstacle speed="1.5" turn_angle="0.6" clearance="40.0"/>
            </Sequence>
            <ReactiveSequence name="StrikeEnemy">
                <TargetDetected range="150.0"/>
                <IsEnemy/>
                <CapacityLeft min_strikes="1"/>
                <InStrikeRange range="30.0"/>
                <Strike/>
            </ReactiveSequence>
            <ReactiveSequence name="PursueEnemy">
                <InSafeDomain boundary_margin="20.0" clearance="15.0"/>
                <TargetDetected range="150.0"/>
                <IsEnemy/>
                <CapacityLeft min_strikes="1"/>
                <InPursueRange range="150.0"/>
                <Pursue speed="2.5" standoff="25.0" lead_time="3.0"/>
            </ReactiveSequence>
            <ReactiveSequence name="Advance">
                <InSafeDomain boundary_margin="20.0" clearance="15.0"/>
                <GoTo x="150.0" y="500.0" speed="2.5" acceptance_radius="50.0"/>
            </ReactiveSequence>
            <ReactiveSequence name="ReturnWhileClear">
                <Inverter>
                    <ObstacleAhead range="40.0" half_angle="0.6"/>
                </Inverter>
                <ReturnHome speed="1.5" acceptance_radius="10.0"/>
            </ReactiveSequence>
            <Hold/>
        </ReactiveFallback>
    </BehaviorTree>
</root>
