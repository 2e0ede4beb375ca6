<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE root SYSTEM "http://example.invalid/behavior_tree.dtd">
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <Evade/>
    </BehaviorTree>
</root>
