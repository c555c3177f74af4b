"""The driller's interfaces: OPC UA for the rig's HMI and SCADA, a web HMI for the bench
and a tablet, both on one status board shared with the control loop."""
