# packtherm onboard service configuration: the bundled example bus (160S20P, 20 Ah LFP
# cells, insulated pack) on the bundled DBC, reading vcan0. Paths are relative to this file.
# Every scalar key can also be set as PACKTHERM_<SECTION>_<KEY> (e.g. PACKTHERM_STATE_DIR);
# command-line flags win over the environment, the environment over this file.
vehicle_id: bus-001
can:
  interface: socketcan        # any python-can interface name
  channel: vcan0
  dbc: ../can/packtherm.dbc   # path relative to this config file
  # further keys go to python-can's Bus: its options for this interface (bitrate, fd,
  # receive_own_messages, ...); any other key is refused
sampler:
  stale_after_s: 2.0          # an input older than this is stale (left out, not reused)
signals:                      # model input (drive-log column name) -> DBC signal
  # value used = decoded physical value * scale + offset; sample: latest (default) or mean
  speed_kmh:       {message: VCU_Drive, signal: VehicleSpeed, scale: 1.0, offset: 0.0, min: 0, max: 150, sample: latest}
  accel_pedal_pct: {message: VCU_Drive, signal: AccelPedalPos, scale: 1.0, offset: 0.0, min: 0, max: 100, sample: latest}
  current_a:       {message: BMS_PackStatus, signal: PackCurrent, scale: 1.0, offset: 0.0, min: -1500, max: 1500, sample: mean}
  voltage_v:       {message: BMS_PackStatus, signal: PackVoltage, scale: 1.0, offset: 0.0, min: 0, max: 1000, sample: mean}
  soc_pct:         {message: BMS_SOC, signal: SOC, scale: 1.0, offset: 0.0, min: 0, max: 100, sample: latest}
  temp_c:          {message: BMS_CellTemp, signal: CellTempMean, scale: 1.0, offset: 0.0, min: -40, max: 100, sample: latest}
  ambient_c:       {message: CCU_Ambient, signal: AmbientAirTemp, scale: 1.0, offset: 0.0, min: -40, max: 80, sample: latest}
  # optional: the heat the active cooler's coolant takes out of the pack, W (docs/cooling.md)
  # cooling_w:     {message: TMS_Chiller, signal: ChillerHeatRemoved, min: 0, max: 20000, sample: mean}
  # optional: a charge the timetable announces, sent at 1 Hz while one is (docs/cooling.md):
  # its start from now, s (negative once started), its length, s, its pack current, A (< 0)
  # charge_in_s:       {message: RC_ChargePlan, signal: ChargeIn, min: -3600, max: 3600, sample: latest}
  # charge_duration_s: {message: RC_ChargePlan, signal: ChargeDuration, min: 0, max: 3600, sample: latest}
  # charge_current_a:  {message: RC_ChargePlan, signal: ChargeCurrent, min: -3000, max: 0, sample: latest}
pack:
  layout: 160S20P             # series x parallel cells
  cooling_w_per_k: 0.0        # hA per cell towards ambient/coolant (0: insulated)
# cell: ../cells/lfp-20ah.yaml          # default: the bundled cell
# model: ../models/narx-city-bus.npz    # default: the bundled forecaster
sensor:
  step_k: 0.5                 # resolution of the CAN temperature (the DBC's CellTempMean)
  lag_s: 0.0                  # first-order lag of the sensor behind the cells (0: none)
  noise_k: 0.02               # noise before the quantisation
  offset_k: 0.0               # known offset of the sensor
estimator: {}                 # further estimator settings (docs/estimator.md)
inputs: {}                    # constants for inputs the vehicle does not send, e.g. ambient_c: 25.0
forecast:
  scenarios: [heat-average, recent]   # recent, hold, aggressive, heat-average
  horizon_s: 120
  advice_scenario: heat-average       # the forecast the pre-cooling advice follows
precool:
  limit_c: 35.0               # top of the paper's optimal 15-35 degC band
  hysteresis_k: 0.5           # switch off only once the peak is this far below the limit
  min_on_s: 60.0
  min_off_s: 30.0
  min_power_w: 1000.0         # the least a recommendation asks of the chiller (its minimum output)
  sigma_margin: 2.0           # advise on the forecast + this many of the estimate's sigma
  cooler_tau_s: 0.0           # the chiller's coolant lag to the cells, s (0: sized as if none)
state:
  dir: ""                     # "": $STATE_DIRECTORY (systemd), else ~/.local/state/packtherm
  save_every_s: 10.0
  max_age_s: 900.0            # an older state file is not resumed
health:
  every_s: 5.0
zenoh:
  mode: peer
  connect: []                 # e.g. [tcp/192.168.1.10:7447], the depot router
  listen: null                # null: tcp/127.0.0.1:7447, unless the zenoh config file sets its own
  config: null                # a zenoh JSON5 file (TLS, access control)
