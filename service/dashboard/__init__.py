"""`packtherm dashboard`: the depot's live web page of the fleet's thermal payloads.

`checks` vets each payload a vehicle sends, `fleet` keeps what was heard, `views` turns it
into the table rows and chart series the page draws, `server` serves the page and its
live updates (aiohttp, server-sent events), and `static/` is everything the page loads.
"""
