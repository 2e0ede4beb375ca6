<?xml version="1.0" encoding="UTF-8"?>
<!--
  A moored threat (blue, coop_search): it does not move; it strikes any enemy
  that comes within strike range while it has strikes left.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <ReactiveFallback name="MooredThreat">
            <Sequence name="StrikeIntruder">
                <TargetDetected range="30.0"/>
                <IsEnemy/>
                <CapacityLeft min_strikes="1"/>
                <InStrikeRange range="30.0"/>
                <Strike/>
            </Sequence>
            <Hold/>
        </ReactiveFallback>
    </BehaviorTree>
</root>
