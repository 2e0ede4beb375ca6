<?xml version="1.0"?>
<root main_tree_to_execute="Engagement">
    <!-- ////////// -->
    <BehaviorTree ID="Engagement">
        <ReactiveFallback name="engagement">
            <Sequence name="evade obstacle">
                <Condition ID="ObstacleDetected"/>
                <Action ID="Evade"/>
            </Sequence>
            <SubTreePlus ID="Pursuit" name="pursue enemy" target="{enemy}" max_speed="2.5"/>
            <RetryUntilSuccesful num_attempts="3">
                <Parallel failure_threshold="-1" success_threshold="1">
                    <SequenceStar>
                        <Inverter>
                            <Condition ID="ObstacleDetected"/>
                        </Inverter>
                        <Action ID="Pursue" speed="1.5"/>
                    </SequenceStar>
                    <Timeout msec="5000">
                        <KeepRunningUntilFailure>
                            <Condition ID="InPursueRange"/>
                        </KeepRunningUntilFailure>
                    </Timeout>
                </Parallel>
            </RetryUntilSuccesful>
        </ReactiveFallback>
    </BehaviorTree>
    <!-- ////////// -->
    <BehaviorTree ID="Pursuit">
        <ReactiveSequence>
            <Condition ID="InPursueRange" range="{pursue_range}"/>
            <ForceSuccess>
                <Action ID="Pursue" speed="{max_speed}"/>
            </ForceSuccess>
            <Repeat num_cycles="2">
                <ForceFailure>
                    <SubTree ID="Loiter" __shared_blackboard="true"/>
                </ForceFailure>
            </Repeat>
        </ReactiveSequence>
    </BehaviorTree>
    <!-- ////////// -->
    <BehaviorTree ID="Loiter">
        <Fallback>
            <Action ID="Evade"/>
        </Fallback>
    </BehaviorTree>
    <!-- ////////// -->
    <TreeNodesModel>
        <Action ID="Evade"/>
        <Condition ID="InPursueRange">
            <input_port default="30.0" name="range">pursue range, m</input_port>
        </Condition>
        <Condition ID="ObstacleDetected"/>
        <Action ID="Pursue">
            <input_port name="speed">pursuit speed, m/s</input_port>
        </Action>
    </TreeNodesModel>
    <!-- ////////// -->
</root>
