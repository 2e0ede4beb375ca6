<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="Mission">
            <Sequence name="ME">
                <ObstacleAhead half_angle="0.6" range="40.0"/>
                <AvoidObstacle clearance="40.0" speed="1.5" turn_angle="0.6"/>
            </Sequence>
            <ReactiveFallback name="PT">
                <Sequence>
                    <InStrikeRange range="30.0"/>
                    <CapacityLeft min_strikes="1"/>
                    <IsEnemy/>
                    <Strike/>
                </Sequence>
                <ReactiveSequence>
                    <InPursueRange range="150.0"/>
                    <CapacityLeft min_strikes="1"/>
                    <InSafeDomain boundary_margin="20.0" clearance="15.0"/>
                    <Pursue guidance="pure" lead_time="3.0" nav_gain="3.0" speed="2.5" standoff="28.0"/>
                </ReactiveSequence>
            </ReactiveFallback>
            <Sequence name="TE">
                <JudgeTargetType type="enemy"/>
                <Inverter>
                    <CapacityLeft min_strikes="1"/>
                </Inverter>
                <EvadeThreat clearance="120.0" speed="2.5"/>
            </Sequence>
            <ReactiveFallback name="TS">
                <ReactiveSequence>
                    <Inverter>
                        <ObstacleAhead half_angle="0.6" range="40.0"/>
                    </Inverter>
                    <ReturnHome acceptance_radius="10.0" speed="1.5"/>
                </ReactiveSequence>
                <Hold/>
            </ReactiveFallback>
        </ReactiveFallback>
    </BehaviorTree>
    <TreeNodesModel>
        <Action ID="Accelerate">
            <input_port name="step" type="double" default="0.5">speed increment per tick, m/s</input_port>
            <input_port name="max_speed" type="double" default="2.5">target speed, m/s</input_port>
            <description>Raises the commanded speed by step per tick up to max_speed. RUNNING while below it; SUCCESS when the commanded speed reaches it.</description>
            <MetadataFields>
                <Metadata time="2.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="8"/>
                <Metadata step.minimum="0.1"/>
                <Metadata step.maximum="1.0"/>
                <Metadata step.tunable="true"/>
                <Metadata max_speed.minimum="1.0"/>
                <Metadata max_speed.maximum="2.7"/>
                <Metadata max_speed.tunable="true"/>
            </MetadataFields>
        </Action>
        <Action ID="AdjustHeading">
            <input_port name="tolerance" type="double" default="0.1">heading error accepted, rad</input_port>
            <input_port name="speed" type="double" default="1.0">speed while turning, m/s</input_port>
            <description>Turns toward the bearing of the focus contact (or of the current waypoint) at speed. RUNNING until within tolerance; then SUCCESS.</description>
            <MetadataFields>
                <Metadata time="3.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="9"/>
                <Metadata tolerance.minimum="0.02"/>
                <Metadata tolerance.maximum="0.5"/>
                <Metadata tolerance.tunable="true"/>
                <Metadata speed.minimum="0.3"/>
                <Metadata speed.maximum="2.0"/>
                <Metadata speed.tunable="true"/>
            </MetadataFields>
        </Action>
        <Condition ID="AreaCovered">
            <input_port name="fraction" type="double" default="0.95">covered fraction of the search area regarded as done</input_port>
            <description>SUCCESS when the team's shared coverage map shows at least fraction of the area covered.</description>
            <MetadataFields>
                <Metadata time="0.5"/>
                <Metadata fraction.minimum="0.5"/>
                <Metadata fraction.maximum="1.0"/>
                <Metadata fraction.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Action ID="AvoidObstacle">
            <input_port name="speed" type="double" default="1.0">avoidance speed, m/s</input_port>
            <input_port name="turn_angle" type="double" default="0.8">smallest heading change, rad</input_port>
            <input_port name="clearance" type="double" default="40.0">distance ahead that must be clear, m</input_port>
            <description>Steers around the obstacle ahead, turning at least turn_angle toward the clearer side at speed. RUNNING while an obstacle is within clearance ahead; SUCCESS when clear; FAILURE when nothing is ahead. Restores safety, so it needs no guard.</description>
            <MetadataFields>
                <Metadata time="5.0"/>
                <Metadata code="7"/>
                <Metadata speed.minimum="0.3"/>
                <Metadata speed.maximum="2.0"/>
                <Metadata speed.tunable="true"/>
                <Metadata turn_angle.minimum="0.2"/>
                <Metadata turn_angle.maximum="1.57"/>
                <Metadata turn_angle.tunable="true"/>
                <Metadata clearance.minimum="10.0"/>
                <Metadata clearance.maximum="100.0"/>
                <Metadata clearance.tunable="true"/>
            </MetadataFields>
        </Action>
        <Condition ID="BelowMaxVelocity">
            <input_port name="max_speed" type="double" default="2.5">speed regarded as maximum, m/s</input_port>
            <description>SUCCESS when the surge speed is below max_speed, so the vehicle can still accelerate.</description>
            <MetadataFields>
                <Metadata time="0.1"/>
                <Metadata max_speed.minimum="1.0"/>
                <Metadata max_speed.maximum="2.7"/>
                <Metadata max_speed.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Condition ID="CapacityLeft">
            <input_port name="min_strikes" type="int" default="1">strikes that must remain</input_port>
            <description>SUCCESS when at least min_strikes strikes remain (paper Fig. 8, "check the capacity").</description>
            <MetadataFields>
                <Metadata time="0.2"/>
                <Metadata min_strikes.minimum="1.0"/>
                <Metadata min_strikes.maximum="10.0"/>
            </MetadataFields>
        </Condition>
        <Condition ID="EnergyLow">
            <input_port name="threshold" type="double" default="0.2">energy fraction regarded as low</input_port>
            <description>SUCCESS when the remaining energy is below threshold (a fraction of a full battery).</description>
            <MetadataFields>
                <Metadata time="0.1"/>
                <Metadata threshold.minimum="0.05"/>
                <Metadata threshold.maximum="0.5"/>
                <Metadata threshold.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Action ID="EvadeThreat">
            <input_port name="speed" type="double" default="2.5">evasion speed, m/s</input_port>
            <input_port name="clearance" type="double" default="80.0">distance to open from the contact, m</input_port>
            <description>Mobile evasion (paper Table 2): turns away from the focus contact at speed until it is clearance away. RUNNING while closer; SUCCESS on reaching clearance; FAILURE when started with the contact already beyond clearance or with no focus contact. It is the manoeuvre that restores safety, so it needs no guard.</description>
            <MetadataFields>
                <Metadata time="8.0"/>
                <Metadata code="6"/>
                <Metadata reacts="true"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.7"/>
                <Metadata speed.tunable="true"/>
                <Metadata clearance.minimum="20.0"/>
                <Metadata clearance.maximum="150.0"/>
                <Metadata clearance.tunable="true"/>
            </MetadataFields>
        </Action>
        <Action ID="GoTo">
            <input_port name="x" type="double">waypoint east coordinate, m (ENU)</input_port>
            <input_port name="y" type="double">waypoint north coordinate, m (ENU)</input_port>
            <input_port name="speed" type="double" default="1.5">transit speed, m/s</input_port>
            <input_port name="acceptance_radius" type="double" default="10.0">distance at which the waypoint counts as reached, m</input_port>
            <description>Drives to the waypoint (x, y) at speed. RUNNING on the way; SUCCESS within acceptance_radius.</description>
            <MetadataFields>
                <Metadata time="20.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="3"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.5"/>
                <Metadata speed.tunable="true"/>
                <Metadata acceptance_radius.minimum="2.0"/>
                <Metadata acceptance_radius.maximum="50.0"/>
                <Metadata acceptance_radius.tunable="true"/>
            </MetadataFields>
        </Action>
        <Condition ID="HeadingSatisfied">
            <input_port name="tolerance" type="double" default="0.1">largest accepted heading error, rad</input_port>
            <description>SUCCESS when the heading error to the bearing of the focus contact (or of the current waypoint when there is no contact) is within tolerance.</description>
            <MetadataFields>
                <Metadata time="0.1"/>
                <Metadata tolerance.minimum="0.02"/>
                <Metadata tolerance.maximum="0.5"/>
                <Metadata tolerance.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Action ID="Hold">
            <description>Commands zero speed, keeping heading and depth. Always SUCCESS; needs no guard.</description>
            <MetadataFields>
                <Metadata time="1.0"/>
                <Metadata code="12"/>
            </MetadataFields>
        </Action>
        <Condition ID="InPursueRange">
            <input_port name="range" type="double" default="120.0">pursue radius, m</input_port>
            <description>SUCCESS when the focus contact is within range, close enough to start a pursuit.</description>
            <MetadataFields>
                <Metadata time="0.3"/>
                <Metadata range.minimum="20.0"/>
                <Metadata range.maximum="150.0"/>
                <Metadata range.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Condition ID="InSafeDomain">
            <input_port name="boundary_margin" type="double" default="20.0">distance kept from the edge of the operating area, m</input_port>
            <input_port name="clearance" type="double" default="15.0">distance kept from every known obstacle, m</input_port>
            <description>SUCCESS when the vehicle is inside the operating area with at least boundary_margin to its edge and at least clearance to every known obstacle: the security domain of paper Def. 4.</description>
            <MetadataFields>
                <Metadata time="0.3"/>
                <Metadata boundary_margin.minimum="5.0"/>
                <Metadata boundary_margin.maximum="100.0"/>
                <Metadata boundary_margin.tunable="true"/>
                <Metadata clearance.minimum="5.0"/>
                <Metadata clearance.maximum="50.0"/>
                <Metadata clearance.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Condition ID="InStrikeRange">
            <input_port name="range" type="double" default="30.0">strike radius, m</input_port>
            <description>SUCCESS when the focus contact is within range (at most the 30 m strike range).</description>
            <MetadataFields>
                <Metadata time="0.3"/>
                <Metadata range.minimum="5.0"/>
                <Metadata range.maximum="30.0"/>
                <Metadata range.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Condition ID="IsEnemy">
            <description>SUCCESS when the own sonar has classified the focus contact as an enemy vehicle.</description>
            <MetadataFields>
                <Metadata time="0.1"/>
            </MetadataFields>
        </Condition>
        <Condition ID="IsFriend">
            <description>SUCCESS when the own sonar has classified the focus contact as a friendly vehicle.</description>
            <MetadataFields>
                <Metadata time="0.1"/>
            </MetadataFields>
        </Condition>
        <Condition ID="IsObstacle">
            <description>SUCCESS when the own sonar has classified the focus contact as an obstacle.</description>
            <MetadataFields>
                <Metadata time="0.1"/>
            </MetadataFields>
        </Condition>
        <Condition ID="JudgeTargetType">
            <input_port name="type" type="std::string" default="enemy">the type the focus contact must have</input_port>
            <description>Judges the focus contact's type from the own sonar classification and the reports of teammates within acoustic range. SUCCESS when it is judged to be of the given type; FAILURE while it is still unknown or of another type.</description>
            <MetadataFields>
                <Metadata time="1.0"/>
                <Metadata type.choices="enemy;friend;obstacle"/>
            </MetadataFields>
        </Condition>
        <Condition ID="ObstacleAhead">
            <input_port name="range" type="double" default="40.0">look-ahead distance, m</input_port>
            <input_port name="half_angle" type="double" default="0.6">half width of the look-ahead sector, rad</input_port>
            <description>SUCCESS when an obstacle lies within range inside plus or minus half_angle of the heading. Its FAILURE means the way ahead is clear: under an Inverter it guards motion (see safety_conditions).</description>
            <MetadataFields>
                <Metadata time="0.2"/>
                <Metadata range.minimum="10.0"/>
                <Metadata range.maximum="150.0"/>
                <Metadata range.tunable="true"/>
                <Metadata half_angle.minimum="0.1"/>
                <Metadata half_angle.maximum="1.57"/>
                <Metadata half_angle.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Action ID="PartitionSearch">
            <input_port name="speed" type="double" default="2.0">search speed, m/s</input_port>
            <input_port name="replan_period" type="double" default="30.0">time between two splits of the uncovered area, s</input_port>
            <input_port name="strip_bias" type="double" default="2.0">stretch of the shares along the search lanes (1: round shares)</input_port>
            <description>Cooperative search by partition: the team's uncovered area (shared coverage map) is split into one share per live vehicle, balanced so the shares take about as long, and each vehicle sweeps its own share; the split is made again every replan_period, when a teammate is lost, or when a vehicle has finished its share. RUNNING while uncovered cells remain; SUCCESS when none does.</description>
            <MetadataFields>
                <Metadata time="10.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="13"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.5"/>
                <Metadata speed.tunable="true"/>
                <Metadata replan_period.minimum="5.0"/>
                <Metadata replan_period.maximum="120.0"/>
                <Metadata replan_period.tunable="true"/>
                <Metadata strip_bias.minimum="1.0"/>
                <Metadata strip_bias.maximum="4.0"/>
                <Metadata strip_bias.tunable="true"/>
            </MetadataFields>
        </Action>
        <Action ID="Pursue">
            <input_port name="speed" type="double" default="2.0">pursuit speed, m/s</input_port>
            <input_port name="standoff" type="double" default="25.0">distance at which the pursuit ends, m (inside the 30 m strike range)</input_port>
            <input_port name="lead_time" type="double" default="5.0">how far ahead along the contact's track to aim (pure guidance), s</input_port>
            <input_port name="guidance" type="std::string" default="pure">pure: pure/lead pursuit of the aim point; pn: proportional navigation</input_port>
            <input_port name="nav_gain" type="double" default="3.0">navigation constant N of pn guidance (turn rate = N x LOS rate), dimensionless</input_port>
            <description>Closes on the focus contact at speed: pure pursuit aiming lead_time ahead of it (guidance pure), or proportional navigation turning nav_gain times the line-of-sight rate (guidance pn). RUNNING while farther than standoff; SUCCESS within standoff; FAILURE when the contact is lost.</description>
            <MetadataFields>
                <Metadata time="15.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="4"/>
                <Metadata reacts="true"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.5"/>
                <Metadata speed.tunable="true"/>
                <Metadata standoff.minimum="5.0"/>
                <Metadata standoff.maximum="30.0"/>
                <Metadata standoff.tunable="true"/>
                <Metadata lead_time.minimum="0.0"/>
                <Metadata lead_time.maximum="30.0"/>
                <Metadata lead_time.tunable="true"/>
                <Metadata guidance.choices="pure;pn"/>
                <Metadata nav_gain.minimum="2.0"/>
                <Metadata nav_gain.maximum="5.0"/>
                <Metadata nav_gain.tunable="true"/>
            </MetadataFields>
        </Action>
        <Action ID="ReturnHome">
            <input_port name="speed" type="double" default="1.5">transit speed, m/s</input_port>
            <input_port name="acceptance_radius" type="double" default="10.0">distance at which home counts as reached, m</input_port>
            <description>Drives to the vehicle's home point at speed. RUNNING on the way; SUCCESS within acceptance_radius.</description>
            <MetadataFields>
                <Metadata time="30.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="11"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.5"/>
                <Metadata speed.tunable="true"/>
                <Metadata acceptance_radius.minimum="5.0"/>
                <Metadata acceptance_radius.maximum="50.0"/>
                <Metadata acceptance_radius.tunable="true"/>
            </MetadataFields>
        </Action>
        <Action ID="Search">
            <input_port name="speed" type="double" default="1.5">search speed, m/s</input_port>
            <input_port name="separation" type="double" default="100.0">distance kept from teammates' tracks, m (swath 2 x 50 m)</input_port>
            <input_port name="lookahead" type="double" default="100.0">radius in which the next uncovered cell is chosen, m</input_port>
            <description>Cooperative search: steers toward the nearest uncovered cell of the team's shared coverage map within lookahead, keeping separation from the teammates' tracks. RUNNING while uncovered cells remain; SUCCESS when none does.</description>
            <MetadataFields>
                <Metadata time="10.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="1"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.5"/>
                <Metadata speed.tunable="true"/>
                <Metadata separation.minimum="50.0"/>
                <Metadata separation.maximum="300.0"/>
                <Metadata separation.tunable="true"/>
                <Metadata lookahead.minimum="20.0"/>
                <Metadata lookahead.maximum="200.0"/>
                <Metadata lookahead.tunable="true"/>
            </MetadataFields>
        </Action>
        <Action ID="Strike">
            <description>Fires one strike at the focus contact. SUCCESS on a hit; FAILURE on a miss, with the contact beyond strike range (30 m) or with no capacity left.</description>
            <MetadataFields>
                <Metadata time="2.0"/>
                <Metadata code="5"/>
                <Metadata reacts="true"/>
            </MetadataFields>
        </Action>
        <Condition ID="TargetDetected">
            <input_port name="range" type="double" default="150.0">detection radius considered, m (sonar limit 150 m)</input_port>
            <description>SUCCESS when the sonar holds a contact (of any type, classified or not) within range; the nearest one becomes the focus contact. FAILURE otherwise.</description>
            <MetadataFields>
                <Metadata time="0.4"/>
                <Metadata range.minimum="20.0"/>
                <Metadata range.maximum="150.0"/>
                <Metadata range.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Condition ID="ThreatInRange">
            <input_port name="range" type="double" default="100.0">threat radius, m</input_port>
            <description>SUCCESS when any contact classified as an enemy is within range.</description>
            <MetadataFields>
                <Metadata time="0.3"/>
                <Metadata range.minimum="30.0"/>
                <Metadata range.maximum="150.0"/>
                <Metadata range.tunable="true"/>
            </MetadataFields>
        </Condition>
        <Action ID="Track">
            <input_port name="distance" type="double" default="60.0">distance kept from the contact, m</input_port>
            <input_port name="speed" type="double" default="2.0">largest tracking speed, m/s</input_port>
            <description>Shadows the focus contact at distance, matching its course. RUNNING while the contact is held; FAILURE when it is lost.</description>
            <MetadataFields>
                <Metadata time="10.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="10"/>
                <Metadata reacts="true"/>
                <Metadata distance.minimum="20.0"/>
                <Metadata distance.maximum="150.0"/>
                <Metadata distance.tunable="true"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.5"/>
                <Metadata speed.tunable="true"/>
            </MetadataFields>
        </Action>
        <Action ID="ZSearch">
            <input_port name="speed" type="double" default="1.5">search speed, m/s</input_port>
            <input_port name="lane_spacing" type="double" default="100.0">distance between legs, m (100 m leaves no gap with a 2 x 50 m swath)</input_port>
            <description>Lawnmower ("Z") search of the vehicle's own sector: parallel legs lane_spacing apart. RUNNING while legs remain; SUCCESS after the last one.</description>
            <MetadataFields>
                <Metadata time="10.0"/>
                <Metadata needs_safety="true"/>
                <Metadata code="2"/>
                <Metadata speed.minimum="0.5"/>
                <Metadata speed.maximum="2.5"/>
                <Metadata speed.tunable="true"/>
                <Metadata lane_spacing.minimum="50.0"/>
                <Metadata lane_spacing.maximum="200.0"/>
                <Metadata lane_spacing.tunable="true"/>
            </MetadataFields>
        </Action>
    </TreeNodesModel>
</root>
