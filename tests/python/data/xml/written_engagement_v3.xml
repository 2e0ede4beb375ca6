<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="3" main_tree_to_execute="Engagement">
    <BehaviorTree ID="Engagement">
        <ReactiveFallback>
            <Sequence name="pursue enemy">
                <Condition ID="InPursueRange" range="40"/>
                <Action ID="Pursue" speed="2.5"/>
            </Sequence>
            <Parallel failure_threshold="1" success_threshold="1">
                <SubTree ID="Loiter" area="patrol_area"/>
            </Parallel>
            <SequenceStar>
                <RetryUntilSuccesful num_attempts="2">
                    <SubTreePlus ID="Loiter" __autoremap="true"/>
                </RetryUntilSuccesful>
            </SequenceStar>
        </ReactiveFallback>
    </BehaviorTree>
    <BehaviorTree ID="Loiter">
        <Inverter>
            <Condition ID="ObstacleDetected"/>
        </Inverter>
    </BehaviorTree>
    <TreeNodesModel>
        <Condition ID="InPursueRange">
            <input_port default="30.0" name="range" type="double">pursue range, m</input_port>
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
            <inout_port default="{enemy}" name="target" type="std::string">contact to pursue</inout_port>
            <MetadataFields>
                <Metadata time="3.0"/>
                <Metadata needs_safety="true"/>
            </MetadataFields>
        </Action>
    </TreeNodesModel>
</root>
