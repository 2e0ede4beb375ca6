<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
<BehaviorTree ID="MainTree">
<ReactiveFallback name="Engage">
<Sequence><ObstacleAhead range="40.0" half_angle="0.6"/><AvoidObstacle speed="1.5" turn_angle="0.6" clearance="40.0"/></Sequence>
<ReactiveSequence><TargetDetected range="150.0"/><IsEnemy/><CapacityLeft min_strikes="1"/><InStrikeRange range="30.0"/><Strike/></ReactiveSequence>
<ReactiveSequence><InSafeDomain boundary_margin="20.0" clearance="15.0"/><TargetDetected range="150.0"/><CapacityLeft min_strikes="1"/><InPursueRange range="150.0"/><Pursue speed="2.5" standoff="28.0" lead_time="3.0"/></ReactiveSequence>
<ReactiveSequence><InSafeDomain boundary_margin="20.0" clearance="15.0"/><TargetDetected range="150.0"/><JudgeTargetType type="enemy"/><EvadeThreat speed="2.5" clearance="120.0"/></ReactiveSequence>
<ReactiveSequence><Inverter><ObstacleAhead range="40.0" half_angle="0.6"/></Inverter><ReturnHome speed="1.5" acceptance_radius="10.0"/></ReactiveSequence>
<Hold/>
</ReactiveFallback>
</BehaviorTree>
</root>
