<?xml version="1.0" encoding="UTF-8" ?>
<!-- Loaded through FASTRTPS_DEFAULT_PROFILES_FILE by rsw's launcher. Frequent initial
     announcements cut the ~3 s discovery stall measured with the defaults to tens of ms. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="rsw_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>30</count>
            <period>
              <nanosec>100000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
