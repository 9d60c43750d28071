"""A subscriber with a wrong md5sum, written from the TCPROS spec with Python's xmlrpc
client and a raw socket: requestTopic on NODE_URI, connect, send a header whose md5sum is
wrong, and print the publisher's reply header fields as 'KEY=VALUE' lines."""
import socket
import struct
import sys
import xmlrpc.client

node_uri, topic, md5 = sys.argv[1], sys.argv[2], sys.argv[3]
code, msg, proto = xmlrpc.client.ServerProxy(node_uri).requestTopic("/wrong_md5_probe", topic, [["TCPROS"]])
assert code == 1, (code, msg)
_, host, port = proto
fields = [b"callerid=/wrong_md5_probe", ("topic=" + topic).encode(), ("md5sum=" + md5).encode(), b"type=*"]
body = b"".join(struct.pack("<I", len(f)) + f for f in fields)
s = socket.create_connection((host, port), timeout=5)
s.sendall(struct.pack("<I", len(body)) + body)


def read_exact(n):
    data = b""
    while len(data) < n:
        chunk = s.recv(n - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return data


total = struct.unpack("<I", read_exact(4))[0]
data = read_exact(total)
i = 0
while i < len(data):
    n = struct.unpack("<I", data[i:i + 4])[0]
    print(data[i + 4:i + 4 + n].decode(), flush=True)
    i += 4 + n
try:
    s.settimeout(2)
    print("CLOSED" if s.recv(1) == b"" else "OPEN", flush=True)
except socket.timeout:
    print("OPEN", flush=True)
