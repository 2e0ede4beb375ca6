<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="Engagement">
    <BehaviorTree ID="Engagement">
        <ReactiveFallback>
            <Sequence name="pursue enemy">
                <InPursueRange range="40"/>
                <Pursue speed="2.5"/>
            </Sequence>
            <Parallel success_count="1">
                <SubTree ID="Loiter" area="{patrol_area}"/>
            </Parallel>
            <SequenceWithMemory>
                <RetryUntilSuccessful num_attempts="2">
                    <SubTree ID="Loiter" _autoremap="true"/>
                </RetryUntilSuccessful>
            </SequenceWithMemory>
        </ReactiveFallback>
    </BehaviorTree>
    <BehaviorTree ID="Loiter">
        <Inverter>
            <ObstacleDetected/>
        </Inverter>
    </BehaviorTree>
    <TreeNodesModel>
        <Condition ID="InPursueRange">
            <input_port name="range" type="double" default="30.0">pursue range, m</input_port>
            <description>Enemy within pursue range</description>
            <MetadataFields>
                <Metadata time="0.2"/>
                <Metadata range.minimum="5.0"/>
                <Metadata range.maximum="150.0"/>
                <Metadata range.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Condition ID="ObstacleDetected"/>
        <Action ID="Pursue">
            <input_port name="speed" type="double">pursuit speed, m/s</input_port>
            <inout_port name="target" type="std::string" default="{enemy}">contact to pursue</inout_port>
            <MetadataFields>
                <Metadata time="3.0"/>
                <Metadata needs_safety="true"/>
            </MetadataFields>
        </Action>
    </TreeNodesModel>
</root>
