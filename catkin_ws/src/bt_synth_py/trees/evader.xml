<?xml version="1.0" encoding="UTF-8"?>
<!--
  The evader of the hunting scenario (blue): it steers around an obstacle
  ahead; flees at 1.5 m/s from an enemy classified within 120 m until 200 m
  are open; otherwise patrols a loop of four waypoints at 1.0 m/s.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="Evade">
            <Sequence name="AvoidCollision">
                <ObstacleAhead range="40.0" half_angle="0.6"/>
                <AvoidObstacle speed="1.5" turn_angle="0.6" clearance="40.0"/>
            </Sequence>
            <Sequence name="Flee">
                <ThreatInRange range="120.0"/>
                <EvadeThreat speed="1.5" clearance="150.0"/>
            </Sequence>
            <KeepRunningUntilFailure>
                <SequenceWithMemory name="Loop">
                    <GoTo x="550.0" y="500.0" speed="1.0" acceptance_radius="20.0"/>
                    <GoTo x="350.0" y="600.0" speed="1.0" acceptance_radius="20.0"/>
                    <GoTo x="250.0" y="350.0" speed="1.0" acceptance_radius="20.0"/>
                    <GoTo x="450.0" y="220.0" speed="1.0" acceptance_radius="20.0"/>
                </SequenceWithMemory>
            </KeepRunningUntilFailure>
        </ReactiveFallback>
    </BehaviorTree>
</root>
