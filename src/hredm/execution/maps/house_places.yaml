# Named poses in the shipped house (map frame, metres and radians). One place per activity of the `simulation`
# catalog, the kitchen and front door of the `real` catalog, the robot's home (its dock) and the user's usual seat.
# A place file of your own (for instance poses picked on your robot's SLAM map) has the same fields.
map: house.yaml
frame_id: map
places:
  home:                 {x: 7.4, y: 0.7, yaw: 1.5708, description: the robot's dock in the living room}
  user_seat:            {x: 6.15, y: 2.6, yaw: -1.5708, description: the user's usual seat, in front of the sofa}
  dining_table:         {x: 2.05, y: 2.4, yaw: -1.5708, description: beside the dining table (eating)}
  bathroom:             {x: 1.8, y: 5.6, yaw: 1.5708, description: the bathroom (cleaning personal hygiene)}
  rehabilitation_area:  {x: 10.3, y: 1.6, yaw: 0.0, description: the parallel bars (rehabilitation)}
  counselling_corner:   {x: 7.8, y: 6.4, yaw: 1.5708, description: the quiet corner (psychological counseling)}
  living_room:          {x: 6.0, y: 1.6, yaw: 3.1416, description: the middle of the living room (active social interaction)}
  assessment_station:   {x: 10.6, y: 6.4, yaw: 0.0, description: beside the examination couch (physical condition assessment)}
  study:                {x: 4.7, y: 6.4, yaw: 1.5708, description: in front of the desk (career training)}
  kitchen:              {x: 1.3, y: 3.2, yaw: 3.1416, description: at the kitchen counter (snacks and water)}
  door:                 {x: 6.0, y: 0.6, yaw: -1.5708, description: inside the front door (going out for a walk)}
