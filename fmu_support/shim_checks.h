/* Checks of the status shim (status_shim.c) on what a host hands to fmi2Instantiate, and the
 * checksum of serialized FMU states. Each check returns 0, or -1 with a sentence in `why`. */
#ifndef EHSS_SHIM_CHECKS_H
#define EHSS_SHIM_CHECKS_H

#include <stddef.h>
#include <stdint.h>

/* The local folder a resource-location URI names, percent-decoded, into `path` (no trailing
 * slash). Accepted: file:/p, file:///p, file://localhost/p (scheme and host in any case),
 * percent-encoded or raw bytes, UTF-8. The folder must exist and hold pythonfmu's
 * slavemodule.txt and the module it names. */
int resource_folder(const char *uri, char *path, size_t cap, char *why, size_t why_cap);

/* `guid` is the FMU's GUID, as `ehss build` wrote it into `resources`/guid.txt from the model
 * description (hosts do not always extract modelDescription.xml). */
int check_guid(const char *resources, const char *guid, char *why, size_t why_cap);

/* CRC-32 (IEEE 802.3, as zlib's crc32) of `n` bytes. */
uint32_t crc32_of(const unsigned char *data, size_t n);

#endif
