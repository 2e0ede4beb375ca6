<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <Fallback>
            <Evade _skipIf="safe &amp;&amp;"/>
        </Fallback>
    </BehaviorTree>
    <TreeNodesModel>
        <Condition ID="ObstacleDetected">
            <description>An obstacle contact is classified within the evasion range</description>
        </Condition>
        <Condition ID="InPursueRange">
            <input_port name="range" type="double" default="30.0">pursue range, m</input_port>
            <MetadataFields>
                <Metadata range.minimum="5.0"/>
                <Metadata range.maximum="150.0"/>
            </MetadataFields>
        </Condition>
        <Action ID="Evade"/>
        <Action ID="Pursue">
            <input_port name="speed" type="double">pursuit speed, m/s</input_port>
        </Action>
    </TreeNodesModel>
</root>
