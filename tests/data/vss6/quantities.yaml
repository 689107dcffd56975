# The quantities of VSS 6.0's spec/quantities.yaml that units.yaml beside this file uses.
temperature:
  definition: Temperature
power:
  definition: Power
datetime:
  definition: Specific point in time
relation:
  definition: Dimensionless relation between two values of the same quantity
