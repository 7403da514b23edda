/*
 * What the status shim checks before pythonfmu's binary sees it, and the checksum of FMU states.
 *
 * pythonfmu 0.7 (fmi2.cpp, fmi2Instantiate) turns every "%20" of the resource location into a
 * space, removes the first "file://" and uses the rest as a folder: it reads slavemodule.txt
 * there and dereferences a NULL Python class when that file or the module it names cannot be
 * opened, so any other URI form (file:/p, file://localhost/p, other percent-escapes such as a
 * non-ASCII folder name), a missing folder or a NULL location crashes the host. FMI 2.0 asks
 * an FMU to accept file URIs in all their RFC 8089 forms; the shim decodes them here and hands
 * pythonfmu "file://" + the decoded path, which pythonfmu passes on unchanged unless the path
 * itself holds "%20" (refused: pythonfmu would load another folder).
 */
#define _GNU_SOURCE
#include "shim_checks.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#define FAIL(...) \
    do { snprintf(why, why_cap, __VA_ARGS__); return -1; } while (0)

static int hex_digit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Strict UTF-8 (no overlong forms, no surrogates), as Python decodes it. */
static int valid_utf8(const unsigned char *s) {
    while (*s) {
        unsigned char c = *s++;
        int more;
        unsigned char lo = 0x80, hi = 0xBF;
        if (c < 0x80) continue;
        if (c >= 0xC2 && c <= 0xDF) more = 1;
        else if (c >= 0xE0 && c <= 0xEF) {
            more = 2;
            if (c == 0xE0) lo = 0xA0;
            if (c == 0xED) hi = 0x9F;
        } else if (c >= 0xF0 && c <= 0xF4) {
            more = 3;
            if (c == 0xF0) lo = 0x90;
            if (c == 0xF4) hi = 0x8F;
        } else return 0;
        for (int i = 0; i < more; i++, s++) {
            if (*s < lo || *s > hi) return 0;
            lo = 0x80, hi = 0xBF;
        }
    }
    return 1;
}

/* The path part of a file URI (RFC 8089): after "file:" either "//" authority "/" path, with an
 * empty or "localhost" authority, or "/" path. */
static const char *path_part(const char *uri, char *why, size_t why_cap) {
    if (strncasecmp(uri, "file:", 5) != 0) {
        const char *colon = strchr(uri, ':');
        int n = colon ? (int)(colon - uri) : (int)strlen(uri);
        snprintf(why, why_cap, "the URI scheme '%.*s' is not supported (only file: URIs are)",
                 n > 32 ? 32 : n, uri);
        return NULL;
    }
    const char *rest = uri + 5;
    if (strncmp(rest, "//", 2) == 0) {
        const char *host = rest + 2;
        const char *slash = strchr(host, '/');
        size_t n = slash ? (size_t)(slash - host) : strlen(host);
        if (n != 0 && !(n == 9 && strncasecmp(host, "localhost", 9) == 0)) {
            snprintf(why, why_cap, "it names the host '%.*s': only local files can be loaded",
                     (int)(n > 64 ? 64 : n), host);
            return NULL;
        }
        rest = host + n;
    }
    if (*rest != '/') {
        snprintf(why, why_cap, "it is not an absolute path");
        return NULL;
    }
    return rest;
}

int resource_folder(const char *uri, char *path, size_t cap, char *why, size_t why_cap) {
    if (uri == NULL || *uri == '\0') FAIL("no resource location was given (fmuResourceLocation)");
    const char *p = path_part(uri, why, why_cap);
    if (p == NULL) return -1;
    size_t n = 0;
    for (; *p; p++) {
        char c = *p;
        if (c == '%') {
            int hi = hex_digit(p[1]), lo = hi < 0 ? -1 : hex_digit(p[2]);
            if (lo < 0) FAIL("a '%%' not followed by two hex digits (broken percent-encoding)");
            c = (char)(hi * 16 + lo);
            if (c == '\0') FAIL("it holds an encoded NUL byte (%%00)");
            p += 2;
        }
        if (n + 1 >= cap) FAIL("the path is longer than %zu bytes", cap - 1);
        path[n++] = c;
    }
    while (n > 1 && path[n - 1] == '/') n--;
    path[n] = '\0';
    if (!valid_utf8((const unsigned char *)path)) FAIL("the decoded path is not valid UTF-8");
    if (strstr(path, "%20") != NULL)
        FAIL("the folder '%s' holds \"%%20\" in its name, which pythonfmu's binary would read "
             "as a space", path);
    struct stat st;
    if (stat(path, &st) != 0) FAIL("the folder '%s' does not exist (%s)", path, strerror(errno));
    if (!S_ISDIR(st.st_mode)) FAIL("'%s' is not a folder", path);
    char file[4352];
    snprintf(file, sizeof file, "%s/slavemodule.txt", path);
    FILE *f = fopen(file, "r");
    if (f == NULL) FAIL("the folder '%s' holds no slavemodule.txt: it is not the resources "
                        "folder of this FMU", path);
    char module[256] = "";
    int got = fgets(module, sizeof module, f) != NULL;
    fclose(f);
    module[strcspn(module, "\r\n")] = '\0';
    if (!got || module[0] == '\0') FAIL("%s is empty", file);
    snprintf(file, sizeof file, "%s/%s.py", path, module);
    if (stat(file, &st) != 0 || !S_ISREG(st.st_mode))
        FAIL("%s, named by slavemodule.txt, is missing", file);
    return 0;
}

int check_guid(const char *resources, const char *guid, char *why, size_t why_cap) {
    if (guid == NULL) FAIL("no fmuGUID was given");
    char file[4352];
    snprintf(file, sizeof file, "%s/guid.txt", resources);
    FILE *f = fopen(file, "r");
    if (f == NULL) FAIL("cannot check the fmuGUID: %s cannot be read", file);
    char expected[128] = "";
    int got = fgets(expected, sizeof expected, f) != NULL;
    fclose(f);
    expected[strcspn(expected, "\r\n")] = '\0';
    if (!got || expected[0] == '\0') FAIL("cannot check the fmuGUID: %s is empty", file);
    if (strcmp(expected, guid) != 0)
        FAIL("fmuGUID '%.100s' is not this FMU's GUID '%s' (the model description of another "
             "FMU or build)", guid, expected);
    return 0;
}

uint32_t crc32_of(const unsigned char *data, size_t n) {
    static uint32_t table[256];
    static int ready = 0;
    if (!ready) {
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t c = i;
            for (int k = 0; k < 8; k++) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
            table[i] = c;
        }
        ready = 1;
    }
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
    return crc ^ 0xFFFFFFFFu;
}
