# The units of VSS 6.0's spec/units.yaml that packtherm's signals use (stand-in, see
# VehicleSignalSpecification.vspec beside this file).
Celsius:
  definition: Temperature measured in degree Celsius
  unit: degree Celsius
  quantity: temperature
  allowed-datatypes: ['numeric']
W:
  definition: Power measured in watts
  unit: watt
  quantity: power
  allowed-datatypes: ['numeric']
iso8601:
  definition: Date and time as an ISO 8601 string
  unit: ISO 8601
  quantity: datetime
  allowed-datatypes: ['string']
ratio:
  definition: Relation measured as ratio
  unit: ratio
  quantity: relation
  allowed-datatypes: ['numeric']
percent:
  definition: Relation measured in percent
  unit: percent
  quantity: relation
  allowed-datatypes: ['numeric']
