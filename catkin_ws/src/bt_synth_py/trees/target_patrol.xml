<?xml version="1.0" encoding="UTF-8"?>
<!--
  The moving target of the tracking scenario (blue): it patrols a loop of four
  waypoints for ever at its top speed (1.5 m/s), steering around obstacles.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="Patrol">
            <Sequence name="AvoidCollision">
                <ObstacleAhead range="40.0" half_angle="0.6"/>
                <AvoidObstacle speed="1.5" turn_angle="0.6" clearance="40.0"/>
            </Sequence>
            <KeepRunningUntilFailure>
                <SequenceWithMemory name="Loop">
                    <GoTo x="850.0" y="250.0" speed="1.5" acceptance_radius="20.0"/>
                    <GoTo x="850.0" y="850.0" speed="1.5" acceptance_radius="20.0"/>
                    <GoTo x="250.0" y="850.0" speed="1.5" acceptance_radius="20.0"/>
                    <GoTo x="250.0" y="250.0" speed="1.5" acceptance_radius="20.0"/>
                </SequenceWithMemory>
            </KeepRunningUntilFailure>
        </ReactiveFallback>
    </BehaviorTree>
</root>
