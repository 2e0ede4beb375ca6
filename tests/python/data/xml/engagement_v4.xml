<?xml version="1.0" encoding="UTF-8"?>
<!-- Engagement of one red AUV: evade obstacles first, then judge the contact and pursue it. -->
<root BTCPP_format="4" main_tree_to_execute="Engagement">
    <BehaviorTree ID="Engagement">
        <ReactiveFallback name="engagement">
            <Sequence name="evade obstacle">
                <ObstacleDetected/>
                <Evade/>
            </Sequence>
            <SubTree ID="Pursuit" name="pursue enemy" target="{enemy}" max_speed="2.5"/>
            <RetryUntilSuccessful num_attempts="3">
                <Parallel success_count="1" failure_count="-1">
                    <SequenceWithMemory>
                        <Inverter>
                            <ObstacleDetected/>
                        </Inverter>
                        <Pursue speed="1.5"/>
                    </SequenceWithMemory>
                    <Timeout msec="5000">
                        <KeepRunningUntilFailure>
                            <InPursueRange/>
                        </KeepRunningUntilFailure>
                    </Timeout>
                </Parallel>
            </RetryUntilSuccessful>
        </ReactiveFallback>
    </BehaviorTree>
    <BehaviorTree ID="Pursuit">
        <ReactiveSequence>
            <InPursueRange range="{pursue_range}"/>
            <ForceSuccess>
                <Pursue speed="{max_speed}"/>
            </ForceSuccess>
            <Repeat num_cycles="2">
                <ForceFailure>
                    <SubTree ID="Loiter" _autoremap="true"/>
                </ForceFailure>
            </Repeat>
        </ReactiveSequence>
    </BehaviorTree>
    <BehaviorTree ID="Loiter">
        <Fallback>
            <Evade/>
        </Fallback>
    </BehaviorTree>
    <TreeNodesModel>
        <Condition ID="ObstacleDetected">
            <description>An obstacle contact is classified within the evasion range</description>
        </Condition>
        <Condition ID="InPursueRange">
            <input_port name="range" type="double" default="30.0">pursue range, m</input_port>
            <MetadataFields>
                <Metadata time="0.2"/>
                <Metadata range.minimum="5.0"/>
                <Metadata range.maximum="150.0"/>
                <Metadata range.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Action ID="Evade">
            <MetadataFields>
                <Metadata time="4.0"/>
                <Metadata needs_safety="true"/>
            </MetadataFields>
        </Action>
        <Action ID="Pursue">
            <input_port name="speed" type="double">pursuit speed, m/s</input_port>
            <MetadataFields>
                <Metadata time="3.0"/>
            </MetadataFields>
        </Action>
        <SubTree ID="Pursuit">
            <input_port name="target"/>
            <input_port name="max_speed"/>
        </SubTree>
    </TreeNodesModel>
</root>
