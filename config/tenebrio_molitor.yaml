# Species preset for the swimmer node: ros2 run superhelix_ros swimmer_node --ros-args --params-file config/tenebrio_molitor.yaml
# The 2-D -> 3-D minor-wavelength conversion of docs/model.md §6 is applied to the published inputs.
swimmer:
  ros__parameters:
    species: tenebrio_molitor
    chirality: opposite
    model: sbt
