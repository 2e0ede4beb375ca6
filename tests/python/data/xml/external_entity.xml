<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE root [
  <!ENTITY secret SYSTEM "file:///etc/passwd">
]>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
    <BehaviorTree ID="MainTree">
        <Sequence name="&secret;">
            <Evade/>
        </Sequence>
    </BehaviorTree>
</root>
