"""An OPC UA client that is not ours: o6 (open62541's C stack), run as its own process.

python o6_client.py URL USER PASSWORD VALUE   (USER "-": anonymous)

Reads the namespace array and the Setpoint node, writes VALUE, prints one JSON line.
"""

from __future__ import annotations

import json
import sys

import o6

url, user, password, value = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
credentials = {} if user == "-" else {"username": user, "password": password}
result: dict[str, object] = {}
# a password over the loopback bench's None policy (a rig's endpoint signs and encrypts)
with o6.Client(url, allowNonePolicyPassword=True, **credentials) as client:
    namespaces = list(client.read("i=2255"))  # Server.NamespaceArray
    node = f"ns={namespaces.index('urn:stickslip:controller')};s=StickSlipController.Setpoint"
    result["before"] = float(client.read(node))
    try:
        client.write(node, o6.Double(value))
        result["write"] = "good"
    except o6.StatusCodeError as error:
        result["write"] = str(error)
print(json.dumps(result), flush=True)
