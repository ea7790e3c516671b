<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <NAVIGATE_TO obj="table"/>
      <RetryUntilSuccessful num_attempts="3">
        <GRASP obj="cup"/>
      </RetryUntilSuccessful>
      <SubTree ID="PlaceCup"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="PlaceCup">
    <Sequence>
      <Condition ID="IS_HOLDING" obj="cup"/>
      <PLACE_ON_TOP obj="shelf"/>
    </Sequence>
  </BehaviorTree>
</root>
