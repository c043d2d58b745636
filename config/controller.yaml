# Sliding mode controller on the balanced reduced model (SI units throughout).
reduced_order: 3          # balanced states the SMC is designed on (the paper: 3)
# Sliding surface s = z2 + G z1. Give G directly (balanced-state sign convention in which every
# entry of B_r is negative), or leave G out and give sliding_poles (1/s, real parts < 0) to place.
G: [4.5552, -2.5701]
# sliding_poles: [-40.0, -15.0]
switching: atan           # sign | atan: sgn(s) or (2/pi) atan(atan_gain s)
atan_gain: 10.0           # 1/(unit of s), slope of the atan smoothing
gain_k: 200.0             # V, switching gain k
voltage_limit: 200.0      # V, actuator saturation
period: 0.0025            # s, zero-order-hold control period
feedback: observer        # observer: Kalman filter on the sensor voltage | state: the paper's full state
observer:
  order: 12               # balanced states of the Kalman filter's model (3 does not work, see README)
  process_noise: 1.0e+3   # V^2, variance of a fictitious disturbance entering like the actuator voltage
  measurement_noise: 1.0e-4  # V^2, variance of the sensor voltage noise (0.01 V std, 0.4 % of the 2.5 V peak)
  # V^2, one independent fictitious disturbance per mode of the filter's model, lowest frequency
  # first (11.9, 61.3, 178.9 Hz; further modes none), each entering like the actuator voltage
  # projected on its mode. The large mode-2 term lets the filter follow mode 2 from the sensor
  # rather than from the model, so the loop stays stable for plants 10 % stiffer or softer, half
  # or twice as damped (spectral radius <= 0.993, `smart-beam robustness`). Leave it out (or [])
  # for the filter of process_noise alone; with that alone (1e5) the nominal loop is as good but a
  # 5 % stiffness error makes it unstable (README, Robustness).
  mode_process_noise: [3.0e+4, 1.0e+7, 3.0e+5]
