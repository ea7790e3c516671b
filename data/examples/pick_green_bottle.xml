<root main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <!-- Navigate to green_bottle -->
      <Action ID="NAVIGATE_TO" obj="green_bottle"/>
      <!-- Grasp green_bottle -->
      <Action ID="GRASP" obj="green_bottle"/>
    </Sequence>
  </BehaviorTree>
</root>
