<?xml version="1.0"?>
<robot name="malformed">
  <link name="base">
</robot>
