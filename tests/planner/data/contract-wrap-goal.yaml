goal:
  kind: wrap
  object: pole                   # an obstacle's name; it is the thing to grasp
  sections: [2, 3]               # 1-based, which sections wrap it
  angle: 300                     # minimum winding angle about the object's axis (deg)
  gap: 0.004                     # wrapping sections stay within this distance of its surface
