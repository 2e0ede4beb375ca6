<?xml version="1.0" encoding="UTF-8"?>
<!--
  Hand-designed tree of the trap role of hunting_roles (red_2): steer
  around an obstacle ahead; inside the security domain, pursue the nearest
  contact that is neither an obstacle nor a friend at full speed, aiming
  ahead of it; without one, drive to the middle of the area (where the
  evader patrols) and wait there for the patrol to drive it in; outside
  the domain head home while the way is clear, else stop.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="Trap">
            <Sequence name="AvoidCollision">
                <ObstacleAhead range="40.0" half_angle="0.6"/>
                <AvoidObstacle speed="1.5" turn_angle="0.6" clearance="40.0"/>
            </Sequence>
            <ReactiveSequence name="PursueEvader">
                <InSafeDomain boundary_margin="20.0" clearance="15.0"/>
                <TargetDetected range="150.0"/>
                <Inverter>
                    <IsObstacle/>
                </Inverter>
                <Inverter>
                    <IsFriend/>
                </Inverter>
                <Pursue speed="2.5" standoff="8.0" lead_time="4.0"/>
            </ReactiveSequence>
            <ReactiveSequence name="WaitInTheMiddle">
                <InSafeDomain boundary_margin="20.0" clearance="15.0"/>
                <GoTo x="400.0" y="470.0" speed="2.0" acceptance_radius="20.0"/>
                <Hold/>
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
