<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="Engagement">
    <BehaviorTree ID="Engagement">
        <Control ID="ReactiveFallback" name="engagement">
            <Control ID="Sequence" name="evade obstacle">
                <Condition ID="ObstacleDetected"/>
                <Action ID="Evade"/>
            </Control>
            <SubTree ID="Pursuit" name="pursue enemy" target="{enemy}" max_speed="2.5"/>
            <Decorator ID="RetryUntilSuccessful" num_attempts="3">
                <Control ID="Parallel" success_count="1" failure_count="-1">
                    <Control ID="SequenceWithMemory">
                        <Decorator ID="Inverter">
                            <Condition ID="ObstacleDetected"/>
                        </Decorator>
                        <Action ID="Pursue" speed="1.5"/>
                    </Control>
                    <Decorator ID="Timeout" msec="5000">
                        <Decorator ID="KeepRunningUntilFailure">
                            <Condition ID="InPursueRange"/>
                        </Decorator>
                    </Decorator>
                </Control>
            </Decorator>
        </Control>
    </BehaviorTree>
    <BehaviorTree ID="Pursuit">
        <Control ID="ReactiveSequence">
            <Condition ID="InPursueRange" range="{pursue_range}"/>
            <Decorator ID="ForceSuccess">
                <Action ID="Pursue" speed="{max_speed}"/>
            </Decorator>
            <Decorator ID="Repeat" num_cycles="2">
                <Decorator ID="ForceFailure">
                    <SubTree ID="Loiter" _autoremap="true"/>
                </Decorator>
            </Decorator>
        </Control>
    </BehaviorTree>
    <BehaviorTree ID="Loiter">
        <Control ID="Fallback">
            <Action ID="Evade"/>
        </Control>
    </BehaviorTree>
    <TreeNodesModel>
        <Condition ID="ObstacleDetected"/>
        <Condition ID="InPursueRange">
            <input_port name="range" type="double" default="30.0">pursue range, m</input_port>
        </Condition>
        <Action ID="Evade"/>
        <Action ID="Pursue">
            <input_port name="speed" type="double">pursuit speed, m/s</input_port>
        </Action>
    </TreeNodesModel>
</root>
