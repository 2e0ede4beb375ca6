<?xml version="1.0" encoding="UTF-8"?>
<!--
  Hand-designed red tree for the adversarial scenario: the yardstick of the
  normalised income there. The structure of the library's reference tree
  (paper Fig. 8, right) in one BehaviorTree: steer around an obstacle ahead;
  strike a classified enemy in strike range; with strikes left, pursue an
  enemy in pursue range inside the security domain; without, evade it;
  otherwise go back to the staging area (the start) while clear, and hold
  there, so the team meets the next enemy together.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="Engage">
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
            <ReactiveSequence name="RespondToEnemy">
                <InSafeDomain boundary_margin="20.0" clearance="15.0"/>
                <TargetDetected range="150.0"/>
                <JudgeTargetType type="enemy"/>
                <Fallback name="ChooseByPosture">
                    <ReactiveSequence name="PursueWhileArmed">
                        <CapacityLeft min_strikes="1"/>
                        <InPursueRange range="150.0"/>
                        <Pursue speed="2.5" standoff="28.0" lead_time="3.0"/>
                    </ReactiveSequence>
                    <EvadeThreat speed="2.5" clearance="120.0"/>
                </Fallback>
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
